"""The Python examples in the docs run as written, in a fresh interpreter from the repository root."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = [(doc.name, k, code) for doc in sorted((ROOT / "docs").glob("*.md"))
            for k, code in enumerate(re.findall(r"```python\n(.*?)```", doc.read_text(), re.S))]


@pytest.mark.parametrize("doc, k, code", EXAMPLES, ids=[f"{d}#{k}" for d, k, _ in EXAMPLES])
def test_docs_example_runs(doc, k, code, built_fmus):
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
