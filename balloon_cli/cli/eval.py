"""`balloon eval`: run the offline detector over a video or image sequence."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from balloon_cli.cli import _console
from balloon_cli.cli.app import app
from balloon_cli.evaluate import EvalReport, evaluate


def _fmt(v: float | None, unit: str = " px") -> str:
    return "–" if v is None else f"{v:.2f}{unit}"


def _render(report: EvalReport) -> None:
    d = report.to_dict()
    table = Table(title=f"balloon eval (profile {report.profile}"
                        f"{', legacy' if report.legacy else ''})",
                  show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    n = max(report.frames, 1)
    w, h = report.resolution_wh
    size = f"{w}x{h}"
    if report.resized:
        iw, ih = report.input_size_wh
        size += f" (resized from {iw}x{ih})"
    table.add_row("source", report.source)
    table.add_row("frames", f"{report.frames}  at {size}")
    table.add_row("detected", f"{report.frames_detected}  ({100 * report.frames_detected / n:.1f}%)")
    table.add_row("tracking", f"{report.frames_tracking}  ({100 * report.frames_tracking / n:.1f}%)")
    table.add_row("lock switches", f"{report.lock_switches}  (steps > {report.switch_distance:g} px)")
    table.add_row("jitter (median / p95)",
                  f"{_fmt(report.jitter_median)} / {_fmt(report.jitter_p95)}")
    table.add_row("speed", f"{report.fps:.1f} frames/s  ({report.seconds:.2f} s)")
    if d["csv"]:
        table.add_row("csv", d["csv"])
    if d["out"]:
        table.add_row("annotated video", d["out"])
    _console.out.print(table)


@app.command("eval")
def eval_(
    video: str = typer.Argument(..., help="Video file, image sequence (image_%04d.jpg), "
                                          "directory or glob of images."),
    profile: str = typer.Option(..., "--profile", "-p", help="Profile NAME "
                                                             "(./profiles/NAME.toml) or path."),
    csv_path: Path = typer.Option(None, "--csv", help="Write one CSV row per frame."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    out: Path = typer.Option(None, "--out", help="Write an annotated mp4 (cells, blob, "
                                                 "track cross, uncertainty circle)."),
    start: int = typer.Option(0, "--start", help="First frame index (0-based)."),
    end: int = typer.Option(None, "--end", help="Stop before this frame index."),
    stride: int = typer.Option(1, "--stride", help="Take every N-th frame."),
) -> None:
    """Run the camera's detector offline, frame by frame, and summarise the track.

    No ground truth is needed: it reports detections, lock time, lock switches and
    the jitter of the locked track.
    """
    kwargs = dict(start=start, end=end, stride=stride, csv_path=csv_path, out_path=out)
    if not as_json and _console.err.is_terminal:
        with Progress(TextColumn("eval"), BarColumn(), MofNCompleteColumn(),
                      TimeRemainingColumn(), console=_console.err, transient=True) as bar:
            task = bar.add_task("eval", total=None)

            def progress(done: int, total: int | None) -> None:
                bar.update(task, completed=done, total=total)

            report = evaluate(video, profile, progress=progress, **kwargs)
    else:
        report = evaluate(video, profile, **kwargs)
    if as_json:
        _console.out.print_json(json.dumps(report.to_dict()))
        return
    _render(report)
