"""Stop requests by signal (SIGINT, SIGTERM, SIGHUP) that take effect at the next communication point.

Python runs signal handlers in the main thread between bytecodes, and the Python code of a
pythonfmu FMU runs in that thread, called from C through fmpy. A handler that raises (Python's
default KeyboardInterrupt) therefore raises into pythonfmu's C++ and corrupts the heap: the
segmentation faults seen on Ctrl-C. Inside ``deferred_signals()`` the handlers only record the
request; the master calls ``check()`` where no FMU call is running, which raises
``RunInterrupted``; every instance is then freed and the log closed as on any failure. More
signals while a call runs only repeat the notice: the call is waited for. A signal whose
disposition is SIG_IGN when the context is entered (``nohup``) stays ignored.

Exit codes: 128 + signal number (SIGINT 130, SIGTERM 143, SIGHUP 129).
"""
from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_pending: list[int] = []  # signal numbers received since the outermost context was entered
_depth = 0
_stopping: int | None = None  # the first stop signal of the current command (see request_stop)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by a signal at a communication point; ``exit_code`` = 128 + signal number."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(f"stopped by {signal.Signals(self.signum).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _notice(text: str) -> None:
    """Write to stderr without Python's buffered streams (a handler may interrupt a print); a closed
    terminal (SIGHUP) must not make the handler raise."""
    try:
        os.write(2, text.encode())
    except OSError:
        pass


def _record(signum, frame) -> None:
    first = request_stop(signum)
    _pending.append(signum)
    name = signal.Signals(signum).name
    if first and len(_pending) == 1:
        _notice(f"\nrailcosim: {name} received: stopping at the next communication point\n")
    else:
        _notice(f"\nrailcosim: {name} received: still stopping, waiting for the FMU call in progress to return\n")


def request_stop(signum: int) -> bool:
    """Note a stop request; True if it is the first of the current command. Handlers outside runs (the
    CLI's) raise only for the first: later signals must not interrupt the stop under way."""
    global _stopping
    if _stopping is not None:
        return False
    _stopping = signum
    return True


def notice_repeat(signum: int) -> None:
    """What a handler says for a signal that arrives while a stop is under way."""
    _notice(f"\nrailcosim: {signal.Signals(signum).name} received: already stopping\n")


def reset() -> None:
    """Forget earlier stop requests (a new command starts in this process)."""
    global _stopping
    _stopping = None
    _pending.clear()


def pending() -> int | None:
    """The first stop signal received and not yet acted on, or None."""
    return _pending[0] if _pending else None


def check() -> None:
    """Raise RunInterrupted if a stop signal is pending. Call only where no FMU call is in progress."""
    if _pending:
        signum = _pending[0]
        _pending.clear()
        raise RunInterrupted(signum)


@contextmanager
def deferred_signals():
    """Within this context, stop signals are recorded for ``check()`` instead of raising.

    Re-entrant; outside the main thread (Dask workers) it does nothing, since only the main thread
    runs signal handlers. On leaving the outermost context the previous handlers come back, and a
    request that arrived after the last ``check()`` is raised then, replacing any error in flight
    (the user asked to stop; what failed meanwhile is a consequence, e.g. a killed FMU build).
    """
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = None
    if _depth == 0:
        previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
        reset()
        for s, handler in previous.items():
            if handler is not signal.SIG_IGN:
                signal.signal(s, _record)
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if previous is not None:
            for s, handler in previous.items():
                signal.signal(s, handler if handler is not None else signal.SIG_DFL)
            check()
