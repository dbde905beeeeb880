"""The `bsplam` command line (CONTRACT §4). Thin: parse options, call a pipeline, print.

Heavy imports live inside each command so `bsplam --help` stays fast.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from bsplam import __version__
from bsplam.errors import InputError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="bsplam: B-spline SPLAM with SRT exploration and kidnapped-robot recovery.",
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"bsplam {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """bsplam command line."""


@app.command()
def worlds() -> None:
    """List the built-in worlds: name, size, one-line description."""
    from bsplam.io.worldfile import builtin_world_names, load_world

    for name in builtin_world_names():
        w = load_world(name)
        x0, y0, x1, y1 = w.bounds()
        typer.echo(f"{name}\t{x1 - x0:.1f} m x {y1 - y0:.1f} m\t{w.description}")


@app.command()
def scan(
    world: Annotated[str, typer.Argument(help="World file or built-in name.")],
    pose: Annotated[
        tuple[float, float, float],
        typer.Option("--pose", help="True pose X Y THETA (world frame)."),
    ],
    noiseless: Annotated[bool, typer.Option("--noiseless", help="No range noise.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Noise seed.")] = 0,
) -> None:
    """Print one simulated scan from a true pose as JSON."""
    import numpy as np

    from bsplam.geometry.se2 import Pose
    from bsplam.io.worldfile import load_world
    from bsplam.sim.laser import Laser

    w = load_world(world)
    laser = Laser(w, w.laser)
    rng = None if noiseless else np.random.default_rng(seed)
    typer.echo(json.dumps(laser.scan(Pose(*pose), rng).to_json_dict()))


@app.command()
def bench(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    quick: Annotated[
        bool, typer.Option("--quick", help="Few repeats: checks the keys, not a measurement.")
    ] = False,
    only: Annotated[
        str | None, typer.Option("--only", help="Comma-separated benchmark names (default all).")
    ] = None,
) -> None:
    """Print the performance figures (medians over repeats, one core)."""
    from bsplam.bench import BENCHMARKS, BenchOptions, render_table, run_benchmarks

    names = None if only is None else [n.strip() for n in only.split(",") if n.strip()]
    unknown = [n for n in names or [] if n not in BENCHMARKS]
    if unknown:
        raise InputError(
            f"--only: unknown benchmark {unknown[0]!r}; known: {', '.join(BENCHMARKS)}"
        )
    results = run_benchmarks(names, BenchOptions(quick=quick))
    if as_json:
        typer.echo(json.dumps(results))
    else:
        from rich.console import Console

        Console().print(render_table(results))


@app.command()
def replay(
    log: Annotated[Path, typer.Argument(help="CARMEN log (plain, .gz or .bz2).")],
    relations: Annotated[
        Path | None,
        typer.Option("--relations", help="Kümmerle et al. relations file: score the trajectory."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output directory (default runs/<log stem>).")
    ] = None,
    max_scans: Annotated[
        int | None, typer.Option("--max-scans", help="Stop after this many scans.")
    ] = None,
    odometry_only: Annotated[
        bool, typer.Option("--odometry-only", help="Localization off: dead reckoning.")
    ] = False,
    loop_closure: Annotated[
        bool,
        typer.Option(
            "--loop-closure",
            help="The keyframe pose graph at the end, as `bsplam run` (off: see the README).",
        ),
    ] = False,
) -> None:
    """Localization and mapping on a recorded CARMEN log (no exploration)."""
    from rich.console import Console
    from rich.table import Table

    from bsplam.io.outputs import prepare_out_dir
    from bsplam.pipeline.interrupts import deferred_interrupts
    from bsplam.pipeline.replay import (
        ReplayOptions,
        check_inputs,
        default_out_dir,
        replay_metrics,
        write_outputs,
    )
    from bsplam.pipeline.replay import replay as run_replay
    from bsplam.progress import progress_reporter

    options = ReplayOptions(
        relations=relations,
        max_scans=max_scans,
        odometry_only=odometry_only,
        loop_closure=loop_closure,
    )
    check_inputs(log, options)
    out_dir = prepare_out_dir(out if out is not None else default_out_dir(log))
    with progress_reporter(f"bsplam replay {log.name}", unit="scans") as update:
        try:
            result = run_replay(log, options, update, update.phase)
        except KeyboardInterrupt:
            print("bsplam: interrupted before the first scan; nothing written", file=sys.stderr)
            raise typer.Exit(130) from None
        update.phase(f"writing the outputs to {out_dir}")
        with deferred_interrupts() as came:
            write_outputs(result, out_dir)
    s = result.stats
    if s.skipped_lines:
        print(
            f"bsplam: warning: {log}: skipped {s.skipped_lines} unusable line(s), first at line "
            f"{s.first_bad_line} ({s.first_bad_reason})",
            file=sys.stderr,
        )
    m = replay_metrics(result)
    table = Table(title=f"bsplam replay {log.name} → {out_dir}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("scans used", str(m["scans_used"]))
    table.add_row("skipped lines", str(m["skipped_lines"]))
    table.add_row("distance (odometry)", f"{m['distance_m']:.1f} m")
    table.add_row("curves", str(m["curves"]))
    table.add_row(
        "ms per scan (mean / p95)",
        f"{m['ms_per_scan']['mean']:.2f} / {m['ms_per_scan']['p95']:.2f}",
    )
    for key, label in (
        ("relations", "relation error"),
        ("online_relations", "before the loop closure"),
        ("odometry_relations", "odometry relation error"),
    ):
        block = m.get(key)
        if block and block["count"]:
            t, r = block["translational_error_m"], block["rotational_error_deg"]
            table.add_row(
                f"{label} ({block['count']})",
                f"{t['mean']:.3f} ± {t['std']:.3f} m, {r['mean']:.2f} ± {r['std']:.2f}°",
            )
    if result.interrupted:
        table.add_row("interrupted", "yes")
    Console().print(table)
    if result.interrupted or came:
        raise typer.Exit(130)


@app.command()
def run(
    world: Annotated[str, typer.Argument(help="World file or built-in name.")] = "lirmm",
    seed: Annotated[int, typer.Option("--seed", help="Seed of every random draw.")] = 0,
    kidnap: Annotated[
        list[str] | None,
        typer.Option("--kidnap", help="STEP:X,Y,THETA (world frame) or STEP:random; repeatable."),
    ] = None,
    odometry_only: Annotated[
        bool, typer.Option("--odometry-only", help="Localization and kidnap handling off.")
    ] = False,
    max_steps: Annotated[
        int | None, typer.Option("--max-steps", help="Stop after this many steps.")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output directory (default runs/<world>-<seed>).")
    ] = None,
    compare: Annotated[
        bool,
        typer.Option(
            "--compare", help="Also run --odometry-only; figures/compare.png side by side."
        ),
    ] = False,
    explorer: Annotated[
        str, typer.Option("--explorer", help="srt (the paper's) or frontier (Yamauchi 1997).")
    ] = "srt",
    no_loop_closure: Annotated[
        bool,
        typer.Option(
            "--no-loop-closure",
            help="No keyframe pose graph, at the end or during the run: the online estimate.",
        ),
    ] = False,
) -> None:
    """Explore WORLD with SRT exploration, B-spline localization and kidnap recovery."""
    from rich.console import Console
    from rich.table import Table

    from bsplam.pipeline.run import execute_compare, execute_run
    from bsplam.progress import progress_reporter

    kidnaps = tuple(kidnap or ())
    with progress_reporter(f"bsplam run {world}") as update:
        if compare:
            outcome = execute_compare(
                world, seed, kidnaps, max_steps, out, explorer, update, phase=update.phase
            )
        else:
            outcome = execute_run(
                world, seed, kidnaps, max_steps, out, odometry_only, explorer, update,
                loop_closure=not no_loop_closure, phase=update.phase,
            )  # fmt: skip
    metrics = outcome.metrics
    table = Table(title=f"bsplam run {metrics['world']} (seed {seed}) → {outcome.out_dir}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in ("steps", "distance_m", "exploration_complete", "coverage", "ate_rmse_m",
                "heading_rmse_rad", "odometry_ate_rmse_m", "online_ate_rmse_m", "map_error_m",
                "online_map_error_m", "collisions",
                "tree_nodes", "curves", "false_kidnap_detections"):  # fmt: skip
        if key not in metrics:  # the online_* keys: only after a loop closure
            continue
        v = metrics[key]
        table.add_row(key, f"{v:.3f}" if isinstance(v, float) else str(v))
    for k in metrics.get("kidnaps", []):
        table.add_row(
            f"kidnap at step {k['step']}",
            f"detected {k['detected_step']}, recovered {k['recovered_step']}, "
            f"error {k['pose_error_m'] if k['pose_error_m'] is None else round(k['pose_error_m'], 3)} m",
        )
    ms = metrics["ms_per_step"]
    table.add_row("ms per step (p50 / p95)", f"{ms['p50']:.2f} / {ms['p95']:.2f}")
    if metrics.get("interrupted"):
        table.add_row("interrupted", "yes")
    Console().print(table)
    if metrics.get("interrupted"):
        raise typer.Exit(130)


@app.command()
def sweep(
    worlds: Annotated[
        str, typer.Option("--worlds", help="Comma-separated worlds (built-in names or files).")
    ],
    seeds: Annotated[str, typer.Option("--seeds", help="Seeds: 1-20, 7, 1,4,9 or 1-5,10.")],
    out: Annotated[Path, typer.Option("--out", help="Output directory of the sweep.")],
    kidnap: Annotated[
        list[str] | None,
        typer.Option(
            "--kidnap",
            help="random (a step and pose from each seed), STEP:random or STEP:X,Y,THETA; "
            "repeatable.",
        ),
    ] = None,
    max_steps: Annotated[
        int | None, typer.Option("--max-steps", help="Stop each run after this many steps.")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Worker processes on this machine (default: one per core)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler", help="Address of an existing Dask scheduler (tcp://host:port)."
        ),
    ] = None,
) -> None:
    """Run every world × seed as independent tasks (Dask); DIR/summary.csv, summary.json.

    Run WORLD-S is exactly `bsplam run WORLD --seed S` with the same options (each summary row
    carries that command); rerunning the sweep skips the complete runs.
    """
    import os

    from rich.console import Console
    from rich.table import Table

    from bsplam.io.options import parse_seeds
    from bsplam.pipeline.sweep import aggregate, make_tasks, run_sweep
    from bsplam.progress import progress_reporter

    world_refs = [w.strip() for w in worlds.split(",") if w.strip()]
    tasks = make_tasks(world_refs, parse_seeds(seeds), tuple(kidnap or ()), max_steps)
    with progress_reporter(f"bsplam sweep → {out}", unit="runs") as update:
        n_workers = workers if workers is not None else os.cpu_count() or 1
        outcome = run_sweep(tasks, out, n_workers, scheduler, progress=update)
    table = Table(
        title=f"bsplam sweep: {len(outcome.rows)} runs → {outcome.out_dir}",
        caption="counts of runs; means over the complete (ok) runs",
    )
    cols = ("ok", "skipped", "error", "interrupted", "pending")
    table.add_column("world")
    for head in ("ok", "skip", "err", "intr", "pend", "coverage", "ATE m", "map err m"):
        table.add_column(head, justify="right")
    for w, agg in aggregate(outcome.rows).items():
        means = [
            f"{agg[k]['mean']:.3f}" if k in agg else "-"
            for k in ("coverage", "ate_rmse_m", "map_error_m")
        ]
        table.add_row(w, *(str(agg[c]) for c in cols), *means)
    Console().print(table)
    failed = [r for r in outcome.rows if r["status"] == "error"]
    if failed:
        print(
            f"bsplam: warning: {len(failed)} run(s) failed, first {failed[0]['world']}-"
            f"{failed[0]['seed']}: {failed[0]['error']} (all in {outcome.out_dir / 'summary.csv'})",
            file=sys.stderr,
        )
    if outcome.interrupted:
        raise typer.Exit(130)


@app.command()
def experiment(
    name: Annotated[
        str, typer.Argument(help="fig5, kidnap, exploration, relations, speed, or all.")
    ],
    world: Annotated[
        list[str] | None, typer.Option("--world", help="World(s) (default: every built-in).")
    ] = None,
    trials: Annotated[int, typer.Option("--trials", help="Kidnaps per world.")] = 5,
    seed: Annotated[int, typer.Option("--seed", help="Base seed.")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="Parallel runs.")] = 2,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    results: Annotated[
        Path, typer.Option("--results", help="With `all`: the Markdown report to write.")
    ] = Path("docs/RESULTS.md"),
) -> None:
    """The paper's experiments with numbers, and the comparisons; `all` writes docs/RESULTS.md."""
    from rich.console import Console
    from rich.table import Table

    from bsplam.pipeline.experiments import (
        BUILTIN_WORLDS,
        EXPERIMENTS,
        ExperimentOptions,
        format_cell,
        run_all,
    )

    if name != "all" and name not in EXPERIMENTS:
        raise InputError(
            f"unknown experiment {name!r}: expected one of {', '.join(EXPERIMENTS)}, all"
        )
    if trials < 1:
        raise InputError(f"--trials {trials}: must be at least 1")
    opts = ExperimentOptions(
        worlds=tuple(world) if world else BUILTIN_WORLDS,
        trials=trials,
        seed=seed,
        workers=workers,
        figures_dir=results.parent / "figures",
    )
    reports = run_all(opts, results) if name == "all" else [EXPERIMENTS[name](opts)]
    if as_json:
        payload = reports[0].json if name != "all" else {r.name: r.json for r in reports}
        typer.echo(json.dumps(payload, default=str))
        return
    console = Console()
    for rep in reports:
        table = Table(title=rep.title)
        for c in rep.columns:
            table.add_column(c)
        for row in rep.rows:
            table.add_row(*[format_cell(v) for v in row])
        console.print(table)
        for note in rep.notes:
            console.print(note)


def main() -> None:
    """Console entry point: one line and exit code 2 on bad input, never a traceback; SIGTERM
    stops a command like Ctrl-C (typer turns a stray KeyboardInterrupt into exit code 130)."""
    from bsplam.pipeline.interrupts import sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            app()
    except InputError as e:
        print(f"bsplam: error: {e}", file=sys.stderr)
        sys.exit(2)
