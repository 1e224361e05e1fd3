"""The master (orchestrator/) is a generic FMI master: no module but the CLI entry point imports the
railway application (railway/), so the master can be read, tested and reused without it."""
from __future__ import annotations

import ast
from pathlib import Path

ORCHESTRATOR = Path(__file__).resolve().parents[2] / "orchestrator"


def _imported_packages(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found


def test_only_the_cli_entry_point_imports_the_railway_application():
    offenders = [p.name for p in sorted(ORCHESTRATOR.glob("*.py"))
                 if p.name != "cli.py" and "railway" in _imported_packages(p)]
    assert offenders == []
