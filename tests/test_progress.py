"""Progress on standard error without a terminal: counts at most every few seconds, phases at once."""

from __future__ import annotations

from bsplam import progress
from bsplam.progress import progress_reporter


def test_a_phase_is_printed_at_once_and_the_count_is_throttled(capsys, monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr(progress, "LINE_INTERVAL_S", 3600.0)
    with progress_reporter("bsplam run lirmm") as report:
        for k in range(100):
            report(k + 1, 100)  # none printed: the first line is due after the interval
        report.phase("loop closure over 12 keyframes")
        report.phase(None)  # back to the count: nothing to print
    err = capsys.readouterr().err.splitlines()
    assert err == ["bsplam run lirmm: loop closure over 12 keyframes"]
