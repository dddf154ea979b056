"""`balloon record`: stream the camera's frames into an mp4 or image files."""

from __future__ import annotations

import json
import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from balloon_cli import profile as profiles
from balloon_cli.cli import console
from balloon_cli.cli.app import app
from balloon_cli.cli.device import PORT_HELP
from balloon_cli.errors import EXIT_USAGE, Interrupted



def _usage(message: str) -> None:
    console.error(message)
    raise typer.Exit(EXIT_USAGE)


def _rate(value: float) -> str:
    for unit, scale in (("MB", 1e6), ("kB", 1e3)):
        if value >= scale:
            return f"{value / scale:.1f} {unit}/s"
    return f"{value:.0f} B/s"


@app.command()
def record(
    output: str = typer.Option(None, "-o", "--output", help="A .mp4 file, or a DIR/ for "
                                                             "frame_NNNNN.jpg (.bmp with --raw)."),
    port: str = typer.Option(None, "--port", "-p", help=PORT_HELP),
    duration: float = typer.Option(None, "--duration", min=0.0, help="Stop after S seconds of "
                                                                      "camera time."),
    frames: int = typer.Option(None, "--frames", min=1, help="Stop after N frames."),
    quality: int = typer.Option(90, "--quality", "-q", min=1, max=100,
                                help="JPEG quality on the camera (1-100)."),
    raw: bool = typer.Option(False, "--raw", help="Uncompressed RGB565 frames saved as 16-bit "
                                                  "BMPs into DIR/ (bit-exact for balloon eval; "
                                                  "slower)."),
    profile: str = typer.Option(None, "--profile", help="Use this profile's frame size, FOV and "
                                                        "locked gains (default: HQVGA, wide, "
                                                        "auto gains)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Record what the camera sees to a video or image files (Ctrl-C stops and keeps all).

    Beside the output goes OUT.times.csv (run.mp4 -> run.times.csv, DIR/ -> DIR.times.csv):
    frame,t_ms,camera_frame, one row per frame kept, in camera milliseconds; gaps in
    camera_frame are frames dropped because they arrived garbled.
    """
    from balloon_cli.device import open_transport
    from balloon_cli.firmware.record import Recorder, check_options, run_recording

    if output is None:
        _usage("missing option '-o' / '--output' (a .mp4 file, or a DIR/ for image files)")
    if duration is not None and frames is not None:
        _usage("--duration and --frames cannot be used together (pick one)")
    check_options(frames=frames or 0, duration_s=duration or 0.0, quality=quality, raw=raw)
    base = profiles.load_named(profile) if profile else profiles.Profile.new("default")
    recorder = Recorder(output, raw=raw, overwrite=force)  # a str keeps DIR/'s trailing "/"
    interrupted = None
    progress = Progress(TextColumn("recording"), BarColumn(),
                        TextColumn("{task.completed} frames, {task.fields[dropped]} dropped, "
                                   "{task.fields[fps]:.1f} fps, {task.fields[rate]}"),
                        TimeElapsedColumn(), console=console.err, transient=True,
                        disable=as_json)
    try:
        with open_transport(port) as transport, progress:
            task = progress.add_task("record", total=frames or None, dropped=0, fps=0.0,
                                     rate="-")

            def on_progress(p) -> None:
                fps = p.frames / p.seconds if p.seconds > 0 else 0.0
                rate = _rate(p.link_bytes / p.seconds) if p.seconds > 0 else "-"
                progress.update(task, completed=p.frames, dropped=p.dropped, fps=fps, rate=rate)

            try:
                run = run_recording(transport, base, recorder, quality=quality,
                                    frames=frames or 0, duration_s=duration or 0.0,
                                    progress=on_progress)
            except Interrupted as exc:
                run, interrupted = exc.result, exc
    except BaseException:
        if not recorder.closed:  # failed before recording started
            recorder.discard()
        raise
    if as_json:
        console.out.print_json(json.dumps(run.to_dict()))
    else:
        console.out.print(_summary(run), markup=False, soft_wrap=True)
    if run.error is not None:
        raise run.error
    if interrupted is not None:
        raise interrupted
    if run.frames == 0:     # nothing saved is a failure, not a result
        from balloon_cli.firmware.record import RecordError

        raise RecordError(f"no frame was saved ({run.dropped} arrived torn or garbled)"
                          if run.dropped else "no frame was saved",
                          hint="check the cable and the camera's script (balloon monitor), "
                               "then record again")


def _summary(run) -> str:
    if run.path is None:
        return "nothing saved" if run.error is not None else "no frame arrived; nothing saved"
    w, h = run.size_wh
    where = f"{run.path}/" if run.kind != "mp4" else str(run.path)
    what = {"mp4": "frames", "jpeg": "JPEG frames", "bmp": "RGB565 BMP frames"}[run.kind]
    times = f"times in {run.times_path}" if run.times_path is not None else "no times file"
    text = f"{run.frames} {what} ({w}x{h}) saved to {where}, {times}"
    if run.fps is not None:
        text += f"; {run.fps:.1f} fps camera time"
    if run.wall_fps is not None and run.bytes_per_second is not None:
        text += f", {run.wall_fps:.1f} fps / {_rate(run.bytes_per_second)} over USB"
    if run.dropped:
        text += f"; {run.dropped} garbled frames dropped"
    return text
