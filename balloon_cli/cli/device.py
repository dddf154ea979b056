"""Commands that talk to the camera: `balloon ports`, `balloon gains`, `balloon sample`,
`balloon emulate`."""

from __future__ import annotations

import json
import os
from pathlib import Path

from typing import Literal

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from balloon_cli import profile as profiles

#: --side: the seed's three sampling blocks (firmware.sample.SIDES).
Side = Literal["left", "center", "right"]
from balloon_cli.cli import console
from balloon_cli.cli.app import app

#: Where each `[camera.gains]` value lives on the sensor (page: registers).
_GAIN_REGISTERS = {
    "exposure": "p0 0x03/0x04", "global_gain": "p0 0xb0", "pre_gain": "p0 0xb1",
    "post_gain": "p0 0xb2", "r_gain": "p0 0xb3", "g_gain": "p0 0xb4", "b_gain": "p0 0xb5",
    "saturation": "p2 0xd0", "saturation_cb": "p2 0xd1", "saturation_cr": "p2 0xd2",
    "contrast": "p2 0xd3", "luma_offset": "p2 0xd5",
}

PORT_HELP = ("Serial port or pyserial URL (e.g. /dev/ttyACM0, COM5, emu://nicla?video=clip.mp4). "
             "Default: $BALLOON_PORT, then auto-detect.")


def _open(port: str | None):
    from balloon_cli.device import open_transport

    return open_transport(port)


def _load_or_default(name: str | None) -> profiles.Profile:
    return profiles.load_named(name) if name else profiles.Profile.new("default")


@app.command()
def ports(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """List connected cameras (Nicla Vision and OpenMV Cams, by USB VID:PID)."""
    from balloon_cli.device import list_cameras

    cameras = list_cameras()
    if as_json:
        console.out.print_json(json.dumps([
            {"device": c.device, "board": c.board, "vid": c.vid, "pid": c.pid,
             "serial_number": c.serial_number, "description": c.description}
            for c in cameras]))
        return
    if not cameras:
        console.err.print("no camera found (plug it in with a data USB cable; "
                           "or try the emulator: balloon emulate)", markup=False)
        return
    for c in cameras:
        console.out.print(c.describe(), markup=False)


@app.command()
def gains(
    profile: str = typer.Option(..., "--profile", help="Profile to store the gains in: NAME "
                                                       "(./profiles/NAME.toml) or a path; created "
                                                       "if missing."),
    port: str = typer.Option(None, "--port", "-p", help=PORT_HELP),
    settle: float = typer.Option(2.0, "--settle", min=0.0, help="Seconds of auto white balance "
                                                                 "and exposure before freezing."),
    lock: float = typer.Option(2.0, "--lock", min=0.0, help="Seconds to wait after freezing."),
    as_json: bool = typer.Option(False, "--json", help="Print the registers as JSON."),
) -> None:
    """Let AWB/AE settle on the camera, read the GC2145 gain registers into a profile."""
    from balloon_cli.firmware.gains import read_gains, store_gains

    target = profiles.resolve(profile, for_writing=True)
    base = profiles.load(target) if target.exists() else profiles.Profile.new(target.stem)
    with console.err.status("letting auto white balance and exposure settle…"), \
            _open(port) as transport:
        values = read_gains(transport, base, settle_s=settle, lock_s=lock)
    path, _written, created = store_gains(target, values)
    data = {"profile": str(path), "created": created, "gains": values.__dict__}
    if as_json:
        console.out.print_json(json.dumps(data))
        return
    table = Table(title=escape(f"gains → {path} ({'created' if created else 'updated [camera]'})"),
                  title_justify="left")
    table.add_column("register")
    table.add_column("GC2145", style="dim")
    table.add_column("value", justify="right")
    for key, value in values.__dict__.items():
        table.add_row(key, _GAIN_REGISTERS[key], str(value))
    console.out.print(table)


@app.command()
def sample(
    side: Side = typer.Option(None, "--side", help="Where the balloon is held."),
    output: Path = typer.Option(None, "-o", "--output", help="CSV to write [default: "
                                                             "samples-SIDE.csv]."),
    profile: str = typer.Option(None, "--profile", help="Use this profile's frame size and "
                                                        "locked gains."),
    port: str = typer.Option(None, "--port", "-p", help=PORT_HELP),
    frames: int = typer.Option(0, "--count", "--frames", min=0,
                               help="Stop after N frames, 9 pairs each (0: no limit)."),
    duration: float = typer.Option(0.0, "--duration", min=0.0, help="Stop after S seconds of "
                                                                     "camera time (0: no limit)."),
    append: bool = typer.Option(False, "--append", help="Add to an existing CSV."),
    force: bool = typer.Option(False, "--force", help="Replace an existing CSV."),
    legacy_text: bool = typer.Option(False, "--legacy-text",
                                     help="Also write the seed's '(a, b), (a, b), (a, b),' "
                                          "text format beside the CSV (FILE.txt)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    cells: str = typer.Option(None, "--cells", metavar="X,Y,W,H",
                              help="Instead of --side: the sampling-grid cells inside this "
                                   "rectangle (frame pixels), every frame [default -o: "
                                   "samples-cells.csv]."),
) -> None:
    """Stream LAB A/B cell means from the live camera into a CSV (Ctrl-C stops and keeps all)."""
    from balloon_cli.errors import Interrupted, SampleError
    from balloon_cli.firmware.sample import SIDES, CsvRecorder, neutral_warning, run_sampling

    if cells is not None:
        if side is not None or legacy_text:
            raise SampleError("--cells replaces --side (and --legacy-text)", hint="pick one")
        from balloon_cli.cli.cells import sample_cells

        return sample_cells(cells, output=output, profile=profile, port=port, frames=frames,
                            duration=duration, append=append, force=force, as_json=as_json)
    if side is None:
        console.error("missing option '--side' (left, center or right; or --cells X,Y,W,H)")
        raise typer.Exit(2)
    if side not in SIDES:
        raise SampleError(f"--side {side!r} is invalid", hint="use left, center or right")
    base = _load_or_default(profile)
    path = output or Path(f"samples-{side}.csv")
    if path.is_dir():
        raise SampleError(f"-o {path} is a directory", hint="pass a CSV file name")
    if append and force:
        raise SampleError("--append and --force contradict each other",
                          hint="--append adds to the CSV, --force replaces it: pick one")
    recorder = CsvRecorder(path, append=append, overwrite=force, legacy_text=legacy_text)
    interrupted = None
    progress = Progress(TextColumn("sampling {task.fields[side]}"), BarColumn(),
                        TextColumn("{task.completed} frames · {task.fields[rate]} pairs/s · "
                                   "mean a, b {task.fields[mean]} · {task.fields[garbled]} "
                                   "garbled"),
                        TimeElapsedColumn(), console=console.err, transient=True,
                        disable=as_json)
    try:
        with _open(port) as transport, progress:
            task = progress.add_task("sample", total=frames or None, side=side, garbled=0,
                                     rate="–", mean="–")

            warned = []

            def on_progress(p) -> None:
                if p.looks_neutral and not warned:
                    warned.append(True)
                    console.warn(neutral_warning(side, p.neutral_share))
                elapsed = progress.tasks[0].elapsed or 0.0
                rate = f"{p.pairs / elapsed:,.0f}" if elapsed > 0 else "–"
                mean = "–" if p.mean_ab is None else f"{p.mean_ab[0]:.1f}, {p.mean_ab[1]:.1f}"
                progress.update(task, completed=p.frames, garbled=p.garbled, rate=rate,
                                mean=mean)

            try:
                run = run_sampling(transport, base, side, recorder, frames=frames,
                                   duration_s=duration, progress=on_progress)
            except Interrupted as exc:
                run, interrupted = exc.result, exc
    except BaseException:
        if not recorder.closed:  # failed before sampling started
            recorder.discard()
        raise
    summary = {"path": str(run.path) if run.path else None, "frames": run.frames,
               "rows": run.rows, "garbled": run.garbled, "lost": run.lost,
               "stopped": run.stopped, "neutral_share": round(run.neutral_share, 4)}
    if legacy_text:
        summary["legacy_text"] = str(recorder.legacy_path) if run.path else None
    if as_json:
        console.out.print_json(json.dumps(summary))
    else:
        saved = f"{run.rows} samples from {run.frames} frames saved to {run.path}" if run.path \
            else "no frame arrived; nothing saved"
        garbled = f"; {run.garbled} garbled lines skipped" if run.garbled else ""
        if run.lost:
            garbled += f"; {run.lost} frames lost on the way"
        console.out.print(f"{saved}{garbled}", markup=False)
    if run.error is not None:
        raise run.error
    if interrupted is not None:
        raise interrupted


@app.command()
def emulate(
    video: Path = typer.Option(None, "--video", help="What the camera sees: a video file or an "
                                                     "image pattern (looped). Default: a "
                                                     "synthetic scene."),
    fps: float = typer.Option(None, "--fps", min=0.1, help="Frame rate of the video "
                                                           "[default: the file's own]."),
    flash: Path = typer.Option(None, "--flash", help="Keep the camera's /flash in this "
                                                     "directory (default: in memory)."),
    realtime: bool = typer.Option(True, "--realtime/--virtual-time",
                                  help="Let sleeps on the camera take wall time."),
) -> None:
    """Serve an emulated Nicla Vision on a pseudo-terminal until Ctrl-C.

    Other tools connect to the printed device, e.g. mpremote connect /dev/pts/N, or
    balloon sample --port /dev/pts/N. The camera's header UART (UART4, the wire to the
    robot's flight controller) is served on a second pty, printed on the next line: open it
    at the baud rate the camera's script uses (115200 until a tool sets another).
    """
    import time

    from balloon_cli.device.emulator import PtyServer, serve_pty
    from balloon_cli.errors import OutputError, VideoError

    if video is not None and "%" not in str(video) and not video.exists():
        raise VideoError(f"{video}: no such file", hint="pass a video file or an image "
                                                        "pattern such as frames/image_%04d.jpg")
    if flash is not None and (flash.exists() and not flash.is_dir()):
        raise OutputError(f"--flash {flash} is a file, not a directory",
                          hint="pass a directory for the camera's /flash (created if missing)")
    if flash is not None and flash.is_dir() and not os.access(flash, os.W_OK | os.X_OK):
        raise OutputError(f"--flash {flash} is not writable", hint="pass a directory you can "
                                                                    "write to")
    try:
        server = serve_pty(str(video) if video else None, fps=fps, realtime=realtime,
                           flash_dir=str(flash) if flash else None)
    except ValueError as exc:   # the emulator cannot read the video
        raise VideoError(str(exc)) from None
    try:
        uart = PtyServer(server.board, bus="uart")
    except BaseException:
        server.stop()
        raise
    console.out.print(server.path, markup=False)
    console.out.print(f"UART4 (robot side): {uart.path}", markup=False)
    console.err.print(f"emulated Nicla Vision on {server.path} (serial "
                       f"{server.board.serial_number}), its UART4 on {uart.path}; Ctrl-C "
                       f"stops it", markup=False)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:  # Ctrl-C is how this command normally ends: exit 0
        console.err.print("emulator stopped", markup=False)
    finally:
        uart.stop()
        server.stop()
