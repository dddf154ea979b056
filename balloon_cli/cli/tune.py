"""`balloon tune`: search detector and colour-model parameters on labelled frames."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal, TYPE_CHECKING

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from balloon_cli import profile as profiles
from balloon_cli.cli import console
from balloon_cli.cli.app import app
from balloon_cli.scoring.space import PARAMETERS, TuneError

Objective = Literal["hits-2fl", "auc"]       # scoring.space.OBJECTIVES
Split = Literal["scene", "interleaved"]      # scoring.space.SPLITS

if TYPE_CHECKING:
    from balloon_cli.scoring.tune import Score


@app.command()
def tune(
    sources: list[str] = typer.Argument(..., help="Frame folders (with a boxes CSV as truth) "
                                                  "or videos (with a MOT/CSV/CVAT truth)."),
    truth: list[Path] = typer.Option(..., "--truth", help="Truth file per source (or one for "
                                                          "all); repeatable."),
    profile: str = typer.Option(..., "--profile", help="The base profile: NAME or path."),
    space: list[str] = typer.Option(None, "--space", help="NAME=LO:HI to search; repeatable. "
                                    "Names: " + ", ".join(PARAMETERS) + " [default: all but "
                                    "elongation_max]."),
    objective: Objective = typer.Option("hits-2fl", "--objective",
                                  help="hits-2fl (hits - 2 x false locks) or auc (success "
                                       "AUC)."),
    trials: int = typer.Option(64, "--trials", min=0, help="Random trials besides the base."),
    seed: int = typer.Option(0, "--seed", help="Search and EM seed."),
    split: Split = typer.Option("scene", "--split",
                              help="scene: leave one scene out (tune on the others, score "
                                   "it; the honest test) | interleaved: hold out every n-th "
                                   "frame (seconds from tuning frames: not a test of "
                                   "generalisation)."),
    scene_gap: int = typer.Option(10, "--scene-gap", min=1,
                                  help="Without a scene column, a frame-number jump larger "
                                       "than this starts a new scene."),
    holdout_every: int = typer.Option(3, "--holdout-every", min=0,
                                      help="--split interleaved: hold out every n-th labelled "
                                           "frame (0: none)."),
    label: str = typer.Option("green", "--label", help="Target label in boxes files."),
    repeats: int = typer.Option(3, "--repeats", min=1,
                                help="Still frames: steps per frame before scoring."),
    workers: int = typer.Option(None, "--workers", min=1,
                                help="Local process pool size [default: CPU count]."),
    dask: str = typer.Option(None, "--dask", help="Run the trials on this Dask scheduler "
                                                  "(tcp://HOST:PORT) instead."),
    output: str = typer.Option(None, "-o", "--output",
                               help="Write the best profile here (NAME or path) "
                                    "[default: BASE-tuned]."),
    table_path: Path = typer.Option(None, "--table", help="Write every trial as CSV."),
    plot: Path = typer.Option(None, "--plot", help="Write a PNG: each trial's objective on "
                              "the tuning frames (x) against the held-out frames (y)."),
    top: int = typer.Option(10, "--top", min=1, help="Trials shown in the table."),
    force: bool = typer.Option(False, "--force", help="Write the tuned profile even when it "
                                                       "scores below the base profile on "
                                                       "held-out frames, and replace existing "
                                                       "-o/--table/--plot files."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Search sensitivity, decay, epsilon, mixture K, background weight, near boost and shape
    limits to maximise an objective on the tuning frames; report held-out scores beside it."""
    from balloon_cli.scoring.tune import tune as run_tune  # numpy, OpenCV: only when tuning

    from balloon_cli.fsio import check_outputs

    base = profiles.load_named(profile)
    out = output or f"{base.name}-tuned"
    check_outputs({"-o": profiles.resolve(out, for_writing=True), "--table": table_path,
                   "--plot": plot}, [*sources, *truth, profiles.resolve(profile)], force=force,
                  makes_parent=("-o",))
    kwargs = dict(space=space or [], objective=objective, trials=trials, seed=seed,
                  split=split, scene_gap=scene_gap, force=force,
                  holdout_every=holdout_every, label=label, repeats=repeats, workers=workers,
                  dask_address=dask, output=out, table=table_path, plot=plot,
                  name=f"{base.name}-tuned" if output is None else None)
    if not as_json and console.err.is_terminal:
        with Progress(TextColumn("tune"), BarColumn(), MofNCompleteColumn(),
                      TimeRemainingColumn(), console=console.err, transient=True) as bar:
            task = bar.add_task("tune", total=None)

            def progress(done: int, total: int) -> None:
                bar.update(task, completed=done, total=total)

            report = run_tune(sources, truth, base, progress=progress, **kwargs)
    else:
        report = run_tune(sources, truth, base, **kwargs)
    if as_json:
        console.out.print_json(json.dumps(report.to_dict()))
    else:
        _render(report, objective, top)
    failed = [t for t in report.trials if t.error]
    for f in report.folds:
        failed += [f.best] if f.best.error else []
    if failed:
        console.warn(f"{len(failed)} of {len(report.trials)} trials failed (first: "
                     f"{failed[0].error}); see --table for each")
    if report.refused:
        raise TuneError(report.refused, hint="the base profile generalises better: keep it, or "
                                             "label more scenes")


def _hfm(s: Score) -> str:
    return f"{s.hits} / {s.false_locks} / {s.misses}"


def _render(report, objective: str, top: int) -> None:
    if report.folds:
        t = Table(title="leave one scene out: tuned on the other scenes, scored on this one "
                        "(hits / false locks / misses)", title_justify="left")
        for col in ("held-out scene", "frames", "base profile", "tuned", "tuned on the others"):
            t.add_column(col, justify="left" if col == "held-out scene" else "right")
        for f in report.folds:
            t.add_row(escape(f.scene), str(f.best.held.frames), _hfm(f.base.held),
                      _hfm(f.best.held), f"{_hfm(f.best.train)} of {f.best.train.frames}")
        t.add_row("all scenes", str(report.held_best.frames), _hfm(report.held_base),
                  _hfm(report.held_best), "", style="bold")
        console.out.print(t)
    else:
        console.out.print("held-out frames are interleaved with the tuning frames (seconds "
                           "apart): this is not a test of generalisation; use --split scene")
    t = Table(title=escape(f"balloon tune: {len(report.trials)} trials ({report.executor}), "
                           f"objective {objective}"
                           + (", on every scene" if report.folds else "")),
              title_justify="left")
    t.add_column("trial", justify="right")
    cols = ("tune hits", "tune FL", "tune obj") if report.folds else \
        ("tune hits", "tune FL", "tune obj", "held hits", "held FL", "held obj")
    for col in cols:
        t.add_column(col, justify="right")
    ranked = sorted((x for x in report.trials if not x.error), key=lambda x: -x.value)[:top]
    rows = [report.base] + [x for x in ranked if x.index != 0]
    for x in rows:
        style = "bold green" if x.index == report.best.index else None
        cells = [f"{x.train.hits}/{x.train.frames}", str(x.train.false_locks), f"{x.value:g}"]
        if not report.folds:
            cells += [f"{x.held.hits}/{x.held.frames}", str(x.held.false_locks),
                      f"{x.held_value:g}"]
        t.add_row(str(x.index) + (" (base)" if x.index == 0 else ""), *cells, style=style)
    console.out.print(t)
    # The winning parameters in a table of their own: one per row, never squeezed.
    best = Table(title=f"trial {report.best.index}: parameters", show_header=False,
                 title_justify="left")
    best.add_column(style="bold")
    best.add_column(justify="right")
    for key, value in report.best.params.items():
        best.add_row(key, f"{value:.4g}")
    if report.best.params:
        console.out.print(best)
    held = "scenes left out" if report.folds else "held-out frames"
    console.out.print(f"{held}: base {_hfm(report.held_base)}, tuned {_hfm(report.held_best)} "
                       f"(hits / false locks / misses)")
    if report.profile_path is not None:
        console.out.print(f"best: trial {report.best.index} → {escape(str(report.profile_path))}"
                           + (f"; table {report.table_path}" if report.table_path else "")
                           + (f"; plot {report.plot_path}" if report.plot_path else ""))
