"""How much a log's relation error owes to chance: the same replay started a few scans late.

A replay is thousands of closed-loop corrections, and one different correction early sends the
map elsewhere. Intel's robot reports no motion for its first 143 scans, so dropping the first k of them
changes nothing a user would call the input, yet the relation error moves: a figure from one start
is one draw. This replays the log from each offset (in parallel) and prints each draw and their
median (relations are relative motions: the start frame does not matter).

    .venv/bin/python benchmarks/relation_spread.py ../shared/data/intel.clf.bz2 \\
        ../shared/data/intel.relations --offsets 0 1 2 3 5 8
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from itertools import islice

import numpy as np

from bsplam.io.carmen import read_relations
from bsplam.metrics import relation_errors
from bsplam.pipeline.replay import Replayer, ReplayOptions, check_inputs


def one_offset(log_path: str, relations_path: str, offset: int) -> tuple[float, float, int]:
    """(mean, std) of the translational relation error [m] and the refused corrections of the
    replay that skips the log's first `offset` scans."""
    log = check_inputs(log_path, ReplayOptions())
    system = Replayer(ReplayOptions())
    for rec in islice(log, offset, None):
        system.step(rec)
    err = relation_errors(
        np.array(system.times), np.array(system.est, float), read_relations(relations_path)
    )
    return (
        float(err.translational.mean()),
        float(err.translational.std()),
        system.status["mismatch"],
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("relations")
    ap.add_argument("--offsets", nargs="+", type=int, default=[0, 1, 2, 3, 5, 8])
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    with ProcessPoolExecutor(a.workers) as pool:
        rows = list(
            pool.map(
                one_offset, [a.log] * len(a.offsets), [a.relations] * len(a.offsets), a.offsets
            )
        )
    for k, (mean, std, refused) in zip(a.offsets, rows):
        print(f"offset {k:>3}: {mean:.3f} ± {std:.3f} m, {refused} refused")
    means = np.array([r[0] for r in rows])
    print(
        f"median {np.median(means):.3f} m, range {means.min():.3f}-{means.max():.3f} m "
        f"over {len(means)} starts"
    )


if __name__ == "__main__":
    main()
