"""`balloon fit`: fit the colour model from sample files into a profile."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from balloon_cli.calibration import fit_files
from balloon_cli.cli import _console
from balloon_cli.cli.app import app


@app.command()
def fit(
    files: list[Path] = typer.Argument(..., help="Sample files: CSV (a,b,...) or the seed's "
                                                 "'(a, b), (a, b),' text."),
    output: str = typer.Option(None, "-o", "--output", "--profile",
                               help="Profile to write: NAME (./profiles/NAME.toml) or a path. "
                                    "Default: the first file's name."),
    name: str = typer.Option(None, "--name", help="Profile name (default: the file's)."),
    epsilon: float = typer.Option(None, "--epsilon", help="Looseness added to the covariance "
                                                          "diagonal [default: 0.2]."),
    robust: bool = typer.Option(False, "--robust", help="Drop outliers (iterative chi-square "
                                                        "trimming) and report them."),
    plot: Path = typer.Option(None, "--plot", help="Write a PNG of the samples and the model."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Fit mean and covariance of A/B samples (a 2-D Gaussian) into a profile TOML.

    Only the profile's [colour] section is replaced; every other section is kept.
    """
    report = fit_files(files, output=output, name=name, epsilon=epsilon, robust=robust,
                       plot=plot)
    data = report.to_dict()
    if as_json:
        _console.out.print_json(json.dumps(data))
        return
    skipped = report.samples.skipped_summary()
    if skipped:
        _console.warn(skipped)
    table = Table(title=escape(f"colour model → {data['profile']}"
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
    if data["plot"]:
        table.add_row("plot", data["plot"])
    _console.out.print(table)
