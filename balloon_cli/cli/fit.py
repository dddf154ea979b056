"""`balloon fit`: fit the colour model from sample files into a profile."""

from __future__ import annotations

import json
from pathlib import Path

from typing import Literal

import typer
from rich.markup import escape
from rich.table import Table

from balloon_cli.cli import console
from balloon_cli.cli.app import app

Model = Literal["gaussian", "mixture"]   # profile.COLOUR_MODELS


@app.command()
def fit(
    files: list[Path] = typer.Argument(None, help="Sample files: CSV (a,b,...) or the seed's "
                                                  "'(a, b), (a, b),' text (optional with "
                                                  "--frames)."),
    output: str = typer.Option(None, "-o", "--output", "--profile",
                               help="Profile to write: NAME (./profiles/NAME.toml) or a path. "
                                    "Default: the first file's name."),
    name: str = typer.Option(None, "--name", help="Profile name (default: the file's)."),
    epsilon: float = typer.Option(None, "--epsilon", help="Looseness added to the covariance "
                                                          "diagonal [default: 0.2]."),
    robust: bool = typer.Option(False, "--robust", help="Drop outliers (iterative chi-square "
                                                        "trimming) and report them."),
    plot: Path = typer.Option(None, "--plot", help="Write a PNG of the samples and the model."),
    model: Model = typer.Option("gaussian", "--model",
                                help="Colour model: gaussian (the seed's) or mixture (EM)."),
    components: int = typer.Option(None, "--components", "-k", min=1, max=3,
                                   help="Mixture components K [default: chosen by BIC]."),
    background: list[Path] = typer.Option(None, "--background",
                                          help="Samples of what must not match (walls, "
                                               "curtains, floor arrows); repeatable."),
    background_weight: float = typer.Option(1.0, "--background-weight", min=0.0,
                                            help="How strongly the background suppresses: "
                                                 "0 never, 1 where it explains a cell better."),
    frames: str = typer.Option(None, "--frames", help="Fit from recorded frames (a folder, "
                                                      "pattern or video) with --boxes."),
    boxes: Path = typer.Option(None, "--boxes", help="Boxes CSV (file,label,x,y,w,h) for "
                                                     "--frames: cells inside --label boxes "
                                                     "are positives, the rest background."),
    label: str = typer.Option("green", "--label", help="The target label in --boxes."),
    holdout_every: int = typer.Option(0, "--holdout-every", min=0,
                                      help="Leave every n-th labelled frame out (for "
                                           "held-out scoring) [default: use all]."),
    l_ceiling: bool = typer.Option(False, "--l-ceiling",
                                   help="Also set the target's l_mean_max from the --boxes: "
                                        "the 95th percentile of the boxes' mean L + 5 (bright "
                                        "walls and windows are rejected)."),
    check_scenes: bool = typer.Option(False, "--check-scenes",
                                      help="With --frames: also fit without each scene of "
                                           "the frames in turn and score the scene left out "
                                           "(how the fit holds up where it was not made)."),
    scene_gap: int = typer.Option(10, "--scene-gap", min=1,
                                  help="With --check-scenes and a boxes CSV without a scene "
                                       "column: a jump of more than this in the frame "
                                       "numbers starts a new scene."),
    target: str = typer.Option(None, "--target", help="Add or replace this colour target of "
                                                      "the profile (one profile may hold "
                                                      "several, e.g. green and purple) "
                                                      "[default: its active target]."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --plot file."),
    strict: bool = typer.Option(False, "--strict", help="Treat a warning (grey passes, two "
                                                         "clusters, too few samples) as an "
                                                         "error: exit 1, write nothing."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Fit a colour model of A/B samples (a 2-D Gaussian, or a mixture) into a profile TOML.

    Only the profile's [colour] section is replaced; every other section is kept. With
    --target, the profile holds several colour targets and the robot picks one at run time.
    """
    if not files and frames is None:
        raise typer.BadParameter("give sample files, or --frames DIR --boxes FILE",
                                 param_hint="'FILES...'")
    if check_scenes and (frames is None or boxes is None or files or holdout_every):
        raise typer.BadParameter("scores a fit from --frames and --boxes alone (no sample "
                                 "files, no --holdout-every)", param_hint="--check-scenes")
    from balloon_cli.colour.fit import fit_files, fit_target  # numpy, scipy: when fitting
    from balloon_cli.fsio import check_outputs

    profile_path = fit_target(files or [], output, frames=frames, label=label)
    # -o updates the profile by design ([colour] only); it must not be one of the inputs
    check_outputs({"--plot": plot, "-o": profile_path},
                  [*(files or []), *(background or []), boxes, frames], force=force,
                  replaceable=("-o",), makes_parent=("-o",))

    options = dict(epsilon=epsilon, robust=robust, model=model, components=components,
                   background_weight=background_weight)
    if check_scenes:  # before anything is written: enough scenes to leave one out?
        _need_two_scenes(boxes, scene_gap)
    report = fit_files(files or [], output=output, name=name, plot=plot,
                       background=background or [], frames=frames, boxes=boxes, label=label,
                       holdout_every=holdout_every, strict=strict, target=target,
                       l_ceiling=l_ceiling, **options)
    data = report.to_dict()
    scenes = None
    if check_scenes:
        from balloon_cli.colour.fit import frames_colour
        from balloon_cli.colour.samples import read_samples
        from balloon_cli.scoring.scenes import check_fit, weak_scenes

        extra = read_samples(background).ab if background else None
        scenes = check_fit(report.profile, frames, boxes,
                           lambda stills: frames_colour(stills, report.profile, label=label,
                                                        background=extra,
                                                        l_ceiling=l_ceiling, **options),
                           label=label, target=target, scene_gap=scene_gap)
        data["scenes"] = {**scenes.to_dict(), "warnings": weak_scenes(scenes)}
    for w in report.warnings:
        console.warn(w.message)
    if report.previous_l_mean_max and not data["l_mean_max"]:
        console.warn(f"the colour model this fit replaced had an L ceiling (l_mean_max = "
                     f"{report.previous_l_mean_max}); the new one has none: fit one with "
                     f"--frames --boxes --l-ceiling, or set it with balloon profile set "
                     f"{report.profile_path} colour.l_mean_max=N")
    if as_json:
        console.out.print_json(json.dumps(data))
        return
    skipped = report.samples.skipped_summary()
    if skipped:
        console.warn(skipped)
    where = data["profile"] + (f" target {data['target']}" if len(data["targets"]) > 1 else "")
    table = Table(title=escape(f"colour model → {where}"
                               f" ({'created' if data['created'] else 'updated [colour]'})"),
                  show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    mean, cov, prec = data["mean"], data["covariance"], data["precision"]
    table.add_row("samples", f"{data['n_samples']}" + (
        f"  ({data['n_dropped']} dropped: {data['drop_reason']})" if data["n_dropped"] else ""))
    table.add_row("mean (a, b)", f"({mean[0]:.3f}, {mean[1]:.3f})")
    table.add_row("covariance", f"[[{cov[0][0]:.3f}, {cov[0][1]:.3f}], "
                                f"[{cov[1][0]:.3f}, {cov[1][1]:.3f}]]")
    table.add_row("epsilon", f"{data['epsilon']:g}")
    table.add_row("precision", f"[[{prec[0][0]:.5f}, {prec[0][1]:.5f}], "
                               f"[{prec[1][0]:.5f}, {prec[1][1]:.5f}]]")
    table.add_row("ellipse (1σ)", f"{data['sigma_major']:.2f} × {data['sigma_minor']:.2f} "
                                  f"at {data['angle_deg']:.1f}°")
    table.add_row("pass threshold", f"{data['pass_share'] * 100:.1f}% of samples have "
                                    f"confidence > T = {data['threshold']:.4f}")
    if data["model"] != "gaussian":
        bic = data["bic"] or {}
        table.add_row("model", f"{data['model']}, K = {len(data['components'])}" + (
            "  (BIC " + ", ".join(f"K={k}: {v:.0f}" for k, v in bic.items()) + ")"
            if len(bic) > 1 else ""))
        for k in data["components"]:
            table.add_row("  component", f"w {k['weight']:.2f}  mean ({k['mean'][0]:.2f}, "
                                         f"{k['mean'][1]:.2f})")
    if data["background"]:
        bg = data["background"]
        table.add_row("background", f"{bg['components']} component(s) from {bg['n_samples']} "
                                    f"samples, weight {bg['weight']:g}; "
                                    f"{(bg['pass_share'] or 0) * 100:.1f}% of them still pass")
    if l_ceiling:
        table.add_row("L ceiling", f"l_mean_max = {data['l_mean_max']} (the chosen blob's "
                                   f"box may have a mean L of at most this)")
    if data["plot"]:
        table.add_row("plot", data["plot"])
    console.out.print(table)
    if scenes is not None:
        from balloon_cli.cli.scenes import print_scenes

        print_scenes(scenes, f"the same fit without each scene, scored on the scene left out "
                             f"(stills: reset, 3 steps each; hit = chosen blob centred in a "
                             f"{label} box)")
        for line in data["scenes"]["warnings"]:
            console.warn(line)


def _need_two_scenes(boxes: Path, scene_gap: int) -> None:
    from balloon_cli.errors import FitError
    from balloon_cli.truth.boxes import load_boxes, scenes

    found = scenes(load_boxes(boxes), scene_gap)
    if len(found) < 2:
        raise FitError(f"--check-scenes: {boxes} holds one scene ({', '.join(found)}): "
                       f"nothing to leave out",
                       hint="label frames of a second spot, add a scene column, or lower "
                            "--scene-gap")
