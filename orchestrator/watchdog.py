"""A wall-clock limit on FMU calls (``simulation.step_timeout``), for FMUs that hang.

A running FMU call cannot be interrupted safely in this process: the FMU's code runs in the
master's own thread (pythonfmu runs Python FMUs in this interpreter) and raising into it corrupts
the heap. So the watchdog does what is honest: a thread that sees one call exceed the limit
reports the instance, the FMI function and the time, lets the run write that message to its log
and close the log, removes the unpacked FMUs, and ends the process at once with exit code 4 (an
FMU failed) without freeing the FMU instances (one of them is still inside the call).
"""
from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

EXIT_CODE = 4

ExpireHandler = Callable[[str], None]  # receives the message; must not block for long


class CallWatchdog:
    """Watches ``current_call()`` -> (instance, function, perf_counter start) or None.

    Use as a context manager around the stepping phase; ``on_expire(message)`` runs in the watchdog
    thread before the process exits.
    """

    def __init__(self, timeout_s: float, current_call: Callable[[], tuple[str, str, float] | None],
                 on_expire: ExpireHandler, describe_time: Callable[[], str] = lambda: ""):
        self.timeout_s = float(timeout_s)
        self._current_call = current_call
        self._on_expire = on_expire
        self._describe_time = describe_time
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="railcosim-call-watchdog", daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        poll = min(0.5, self.timeout_s / 4)
        while not self._stop.wait(poll):
            call = self._current_call()
            if call is None:
                continue
            instance, function, started = call
            elapsed = time.perf_counter() - started
            if elapsed > self.timeout_s and self._current_call() is call:
                self._expire(instance, function, elapsed)

    def _expire(self, instance: str, function: str, elapsed: float) -> None:
        when = self._describe_time()
        message = (f"FMU instance '{instance}': {function} has not returned after {elapsed:.1f} s wall-clock "
                   f"(simulation.step_timeout = {self.timeout_s:g} s){when}. A running FMU call cannot be "
                   f"interrupted safely: the log is closed and railcosim exits with code {EXIT_CODE} without "
                   "freeing the FMU instances")
        try:
            self._on_expire(message)
        finally:
            try:
                os.write(2, f"railcosim: error: {message}\n".encode())
            except OSError:
                pass
            os._exit(EXIT_CODE)
