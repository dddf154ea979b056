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
    from balloon_cli.colour.fit import fit_files, fit_target  # numpy, scipy: when fitting
    from balloon_cli.fsio import check_outputs

    profile_path = fit_target(files or [], output, frames=frames, label=label)
    # -o updates the profile by design ([colour] only); it must not be one of the inputs
    check_outputs({"--plot": plot, "-o": profile_path},
                  [*(files or []), *(background or []), boxes, frames], force=force,
                  replaceable=("-o",), makes_parent=("-o",))

    report = fit_files(files or [], output=output, name=name, epsilon=epsilon, robust=robust,
                       plot=plot, model=model, components=components,
                       background=background or [], background_weight=background_weight,
                       frames=frames, boxes=boxes, label=label, holdout_every=holdout_every,
                       strict=strict, target=target, l_ceiling=l_ceiling)
    data = report.to_dict()
    for w in report.warnings:
        console.warn(w.message)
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
