"""Exploration after a kidnap merge (`SRTExplorer.adopt`), in the whole system: the merged tree
holds the depth-first search the kidnap interrupted and the one the merge ended; both must be
finished before the run ends."""

from pathlib import Path

from bsplam.pipeline.run import execute_run

WORLD = Path(__file__).parents[1] / "data" / "worlds" / "two_rooms.yaml"


def test_after_a_merge_the_run_explores_on_and_ends_complete(tmp_path: Path) -> None:
    # carried after 18 s (the first room partly seen) back toward the start, facing the wall
    o = execute_run(str(WORLD), seed=2, kidnaps=("180:2.0,2.0,1.5707963",), out_dir=tmp_path)
    m = o.metrics
    (k,) = m["kidnaps"]
    assert k["detected_step"] is not None and k["recovered_step"] is not None
    assert m["exploration_complete"] is True
    # the unkidnapped run (seed 2) covers 1.00; stopping at the merged tree's root gave 0.84
    assert m["coverage"] >= 0.95
    assert m["collisions"] == 0
