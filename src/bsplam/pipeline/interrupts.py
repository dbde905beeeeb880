"""SIGINT / SIGTERM handling shared by `run`, `replay` and `sweep`.

The rule: in the step loops of `run` and `replay` both signals are recorded
(`deferred_interrupts`) and the loop stops between two steps with what was done: a
`KeyboardInterrupt` raised inside compiled (numba) code would surface as a `SystemError` and lose
the run. While results are assembled and written they wait the same way, so that no output set
is cut short. Outside those (set-up, the sweep's parent waiting on its workers) both raise
`KeyboardInterrupt` (`sigterm_as_interrupt`). Signal handlers can only be
installed from the main thread; elsewhere (a worker thread) the helpers do nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[list[int]]:
    """SIGINT and SIGTERM wait until the block ends (the list gets the signals that came), so
    the files being written are all written; the caller decides what to do after."""
    came: list[int] = []
    if not _main_thread():
        yield came
        return
    old = {s: signal.signal(s, lambda signum, frame: came.append(signum)) for s in STOP_SIGNALS}
    try:
        yield came
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt like SIGINT, so both end the loop the same way."""
    if not _main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while worker processes start: they inherit it, so a Ctrl-C on the terminal
    (sent to the whole process group) reaches only the parent process, which stops them itself."""
    if not _main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
