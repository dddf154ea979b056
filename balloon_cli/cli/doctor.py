"""`balloon doctor`: versions, compiled kernels, extras, cameras and their firmware."""

from __future__ import annotations

import json

import typer
from rich.markup import escape
from rich.table import Table

from balloon_cli.cli import console
from balloon_cli.cli.app import app


@app.command()
def doctor(
    port: str = typer.Option(None, "--port", "-p", help="Also ask this camera (a device, an "
                             "emu:// URL, or auto) for its firmware version."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Show what this installation is and what it can reach: Python, package versions,
    compiled kernels (and how to get them), extras, cameras on USB, a camera's firmware."""
    from balloon_cli.doctor import PACKAGES, diagnose

    report = diagnose(port)
    if as_json:
        console.out.print_json(json.dumps(report))
        return
    t = Table(title=f"balloon {report['balloon']} on Python {report['python']} "
                    f"({escape(report['platform'])})", show_header=False,
              title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    for dist, version in report["packages"].items():
        t.add_row(dist, escape((version or "not installed") + f"  ({PACKAGES[dist]})"))
    kernels = report["kernels"]
    t.add_row("compiled kernels", "all in use" if report["compiled"] else ", ".join(
        f"{k}: {v}" for k, v in kernels.items() if v != "native") or "none")
    t.add_row("micropython", report["micropython"] or "not found (tests skip it)")
    cams = report["cameras"]
    t.add_row("cameras on USB", ", ".join(f"{c['device']} ({c['board']})" for c in cams)
              or "none")
    cam = report["camera"]
    if cam is not None:
        t.add_row(f"camera at {escape(cam['port'])}", escape(
            cam.get("error") or f"OpenMV {cam['firmware']} on {cam['board']}"))
    console.out.print(t)
    if report["kernels_fix"]:
        console.warn(f"pure Python is used (about half the speed of balloon eval): "
                     f"{report['kernels_fix']}")
