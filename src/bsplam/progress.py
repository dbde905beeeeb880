"""Progress on standard error: a rich bar on a terminal, a line every few seconds otherwise."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator

LINE_INTERVAL_S = 5.0  # without a terminal (CI logs, pipes), one progress line this often

PhaseCallback = Callable[[str | None], None]  # what runs now besides the count; None: the count


def no_phase(text: str | None) -> None:
    """The phase callback when nobody watches."""


class ProgressReporter:
    """`reporter(done, total)` counts steps (total None when unknown); `reporter.phase(text)`
    names work that the count does not show (a loop closure, the outputs being written),
    `reporter.phase(None)` goes back to the count."""

    def __init__(self, update: Callable[[int, int | None], None], phase: PhaseCallback) -> None:
        self._update = update
        self.phase = phase

    def __call__(self, done: int, total: int | None) -> None:
        self._update(done, total)


@contextlib.contextmanager
def progress_reporter(label: str, unit: str = "steps") -> Iterator[ProgressReporter]:
    """Yields a `ProgressReporter` drawing on standard error."""
    from rich.console import Console

    err = Console(stderr=True)
    if err.is_terminal:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        bar = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=err,
            transient=True,
        )
        with bar:
            task = bar.add_task(label, total=None)
            yield ProgressReporter(
                lambda done, total: bar.update(task, completed=done, total=total),
                lambda text: bar.update(
                    task, description=label if text is None else f"{label}: {text}"
                ),
            )
        return
    last = [time.monotonic()]

    def line(done: int, total: int | None) -> None:
        now = time.monotonic()
        if now - last[0] >= LINE_INTERVAL_S:
            last[0] = now
            of = f"/{total}" if total else ""
            print(f"{label}: {done}{of} {unit}", file=sys.stderr, flush=True)

    def phase(text: str | None) -> None:
        if text is not None:
            print(f"{label}: {text}", file=sys.stderr, flush=True)

    yield ProgressReporter(line, phase)
