"""Commands that run the detector on the camera: `balloon flash`, `balloon monitor`,
`balloon sim`."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Literal

import typer
from rich.markup import escape
from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TransferSpeedColumn

from balloon_cli import profile as profiles
from balloon_cli.cli import console
from balloon_cli.cli.app import app
from balloon_cli.cli.device import PORT_HELP
from balloon_cli.errors import EXIT_USAGE, Interrupted

_STEPS = {"render": "rendering main.py", "compare": "comparing with the camera's main.py",
          "upload": "uploading main.py", "swap": "moving main.py into place",
          "reset": "resetting the camera", "wait": "waiting for the detector's first frames",
          "copy": "copying main.py to the drive"}


def _usage(message: str) -> typer.Exit:
    console.error(message)
    return typer.Exit(EXIT_USAGE)


def _xy(v) -> str:
    return "–" if v is None else (str(v) if isinstance(v, int) else f"{v:.1f}")


@app.command()
def flash(
    profile: str = typer.Option(None, "--profile", help="Profile to render main.py from: NAME "
                                                        "(./profiles/NAME.toml) or a path."),
    port: str = typer.Option(None, "--port", "-p", help=PORT_HELP),
    dry_run: bool = typer.Option(False, "--dry-run", help="Render and validate main.py only; "
                                                          "do not touch the camera."),
    output: Path = typer.Option(None, "-o", "--output", help="Write the rendered main.py to "
                                                             "FILE (implies --dry-run)."),
    drive: Path = typer.Option(None, "--drive", help="Copy main.py to the camera's mounted USB "
                                                     "drive (the one holding .openmv_disk) "
                                                     "instead of using the REPL."),
    no_reset: bool = typer.Option(False, "--no-reset", help="Do not reset the camera afterwards "
                                                            "(main.py starts at the next reset)."),
    restore: bool = typer.Option(False, "--restore", help="Swap /flash/main.py.bak back into "
                                                          "place (undo the last flash)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Render main.py from a profile, deploy it to the camera, and check that it runs."""
    from balloon_cli.firmware import flash as flashing

    steps = Progress(TextColumn("{task.description}"), BarColumn(), DownloadColumn(),
                     TransferSpeedColumn(), console=console.err, transient=True,
                     disable=as_json)
    with steps:
        task = steps.add_task("connecting", total=None)

        def on_step(what: str) -> None:
            steps.update(task, description=_STEPS.get(what, what), completed=0, total=None)

        def on_progress(done: int, total: int) -> None:
            steps.update(task, completed=done, total=total)

        if restore:
            if profile or dry_run or output or drive:
                raise _usage("--restore takes only --port, --no-reset and --json")
            result = flashing.restore(port, reset=not no_reset, on_step=on_step)
        else:
            if not profile:
                raise _usage("--profile is required (or pass --restore)")
            result = flashing.flash(profiles.load_named(profile), port=port, dry_run=dry_run,
                                    output=output, drive=drive, reset=not no_reset,
                                    progress=on_progress, on_step=on_step)
    if as_json:
        console.out.print_json(json.dumps(result.to_dict()))
        return
    _render_flash(result, restore)


def _render_flash(result, restored: bool) -> None:
    say = console.out.print
    size = f"{result.size} bytes, sha256 {result.sha256[:12]}"
    if result.method == "file":
        where = f"written to {result.target}" if result.target else "valid MicroPython"
        say(escape(f"main.py: {where} ({size}; rendered and checked in "
                   f"{result.render_seconds:.2f} s)"))
        return
    if restored:
        say(escape(f"restored {result.target} from {result.backup} ({size})"))
    elif result.uploaded:
        kept = f"; previous kept as {result.backup}" if result.backup else ""
        say(escape(f"main.py → {result.target} ({size}{kept})"))
    else:
        say(escape(f"main.py on the camera is already up to date ({size})"))
    if result.frames:
        f = result.frames[-1]
        lock = f"tracking at ({_xy(f.x)}, {_xy(f.y)})" if f.tracking else "not tracking"
        say(escape(f"detector running: {len(result.frames)} frames received, {lock}"))
    elif result.reset:
        say("camera reset")
    if result.note:
        console.warn(result.note)
    say(f"done in {result.seconds:.1f} s", markup=False)


@app.command()
def monitor(
    port: str = typer.Option(None, "--port", "-p", help=PORT_HELP),
    duration: float = typer.Option(None, "--duration", min=0.0, help="Stop after S seconds "
                                                                     "(default: until Ctrl-C)."),
    frames: int = typer.Option(None, "--frames", min=1, help="Stop after N frames."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per line: "
                                                       "frames, text and a final summary."),
    uart: str = typer.Option(None, "--uart", metavar="DEVICE",
                             help="Read the robot link instead of USB: the serial device wired "
                                  "to the camera's UART4 (a USB-UART adapter), or "
                                  "emu://nicla?serial=UID&bus=uart."),
    baud: int = typer.Option(115200, "--baud", help="With --uart: the profile's "
                                                    "[output.uart] baud."),
    fmt: UartFormat = typer.Option("binary", "--format", help="With --uart: the profile's "
                                                              "[output.uart] format."),
    select: int = typer.Option(None, "--select", min=0, max=7, metavar="ID",
                               help="With --uart: first send the robot's T<ID> command "
                                    "(choose the colour target by its id)."),
) -> None:
    """Show the running detector's per-frame lines live (lock, position, radius, rate).

    Only reads the port: main.py keeps running. Reconnects when the camera resets. With
    --uart, reads what the robot receives instead (the packet of balloon_cli.link).
    """
    if uart is None:
        for flag, value, default in (("--baud", baud, 115200), ("--format", fmt, "binary"),
                                     ("--select", select, None)):
            if value != default:
                raise typer.BadParameter("needs --uart DEVICE", param_hint=f"'{flag}'")
    else:
        if port is not None:
            raise typer.BadParameter("--port is the USB link; --uart reads the robot link: "
                                     "give one", param_hint="'--uart'")
        _monitor_uart(uart, baud, fmt, select, duration, frames, as_json)
        return
    from rich.live import Live

    from balloon_cli.device import open_transport
    from balloon_cli.firmware.monitor import monitor as run_monitor

    def emit(obj: dict) -> None:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()

    live = Live("waiting for the camera's frames…", console=console.err, transient=False,
                auto_refresh=False, redirect_stdout=False, redirect_stderr=False)

    def status(stats) -> str:
        f = stats.last
        rate = "–" if stats.fps is None else f"{stats.fps:.1f}"
        if f is None:
            where = "no frame yet"
        elif f.tracking:
            where = f"LOCKED  x {_xy(f.x)}  y {_xy(f.y)}  r {_xy(f.radius)}"
        else:
            where = "searching"
        blob = "" if f is None or f.box is None else f"  blob {f.box[2]}x{f.box[3]}"
        names = stats.header.get("targets") if stats.header else None
        target = ""
        if isinstance(names, list) and len(names) > 1 and isinstance(stats.target, int) \
                and 0 <= stats.target < len(names):
            target = f"target {names[stats.target]}  "
        return (f"frame {f.n if f else '–'}  {rate} fps  {target}{where}{blob}  "
                f"| {stats.frames} frames, {stats.garbled} garbled, "
                f"{stats.reconnects} reconnects")

    live_ok = not as_json and console.err.is_terminal  # one redrawn line on a terminal

    def on_frame(frame, stats) -> None:
        if as_json:  # the target: the header's, then each BALLOON-TARGET line's
            emit({"type": "frame", **frame.to_dict(), "target": stats.target})
        elif live_ok:
            live.update(escape(status(stats)), refresh=True)
        elif stats.frames % 10 == 0:  # a log, not a redrawn line, when stderr is a pipe
            console.err.print(status(stats), markup=False, highlight=False)

    def on_text(text: str, stats) -> None:
        if as_json:
            emit({"type": "text", "text": text})
        else:
            console.err.print(text, markup=False, highlight=False)

    def on_reconnect(attempt: int) -> None:
        from balloon_cli.firmware.monitor import MAX_RECONNECTS

        console.warn(f"the link to the camera dropped; reconnecting (attempt {attempt} of "
                     f"{MAX_RECONNECTS})")

    interrupted = None
    with open_transport(port, enter_raw=False) as transport:
        if live_ok:
            live.start()
        try:
            result = run_monitor(transport, duration_s=duration, max_frames=frames,
                                 on_frame=on_frame, on_text=on_text,
                                 on_reconnect=on_reconnect, on_silent=console.warn)
        except Interrupted as exc:
            result, interrupted = exc.result, exc
        finally:
            if live_ok:
                live.stop()
    summary = {"type": "summary", "stopped": result.stopped, **result.stats.to_dict()}
    if as_json:
        emit(summary)
    else:
        s = result.stats
        rate = "" if s.fps is None else f", {s.fps:.1f} fps"
        console.out.print(f"{s.frames} frames{rate}; {s.garbled} garbled lines skipped; "
                           f"{s.reconnects} reconnects; stopped: {result.stopped}",
                           markup=False)
        if not s.frames and result.error is None:
            console.warn("no per-frame line arrived: is the detector on the camera? "
                          "(balloon flash --profile P)")
    if result.error is not None:
        raise result.error
    if interrupted is not None:
        raise interrupted


UartFormat = Literal["binary", "line"]   # firmware.uart.FORMATS


def _monitor_uart(device: str, baud: int, fmt: str, select: int | None,
                  duration: float | None, frames: int | None, as_json: bool) -> None:
    from balloon_cli.firmware.uart import follow, open_uart

    def on_frame(frame, stats) -> None:
        if as_json:
            sys.stdout.write(json.dumps({"type": "frame", **frame.to_dict()}) + "\n")
            sys.stdout.flush()
        elif stats.frames % 10 == 1 or stats.switches and frame.target != prev[0]:
            where = (f"LOCKED  x {_xy(frame.x)}  y {_xy(frame.y)}  r {_xy(frame.radius)}"
                     if frame.tracking else "searching")
            target = "" if frame.target is None else f"target {frame.target}  "
            console.err.print(f"frame {frame.n}  {target}{where}  | {stats.frames} frames, "
                              f"{stats.garbled} garbled", markup=False, highlight=False)
        prev[0] = frame.target

    prev: list = [None]
    interrupted = None
    port = open_uart(device, baud)
    try:
        result = follow(port, fmt=fmt, duration_s=duration, max_frames=frames, select=select,
                        on_frame=on_frame, on_silent=console.warn)
    except Interrupted as exc:
        result, interrupted = exc.result, exc
    finally:
        port.close()
    s = result.stats
    if as_json:
        sys.stdout.write(json.dumps({"type": "summary", "stopped": result.stopped,
                                     **s.to_dict()}) + "\n")
    else:
        rate = "" if s.fps is None else f", {s.fps:.1f} fps"
        console.out.print(f"{s.frames} frames{rate} on the UART; {s.garbled} garbled, "
                          f"{s.skipped_bytes} noise bytes skipped; {s.switches} target "
                          f"switches; stopped: {result.stopped}", markup=False)
    if result.error is not None:
        raise result.error
    if interrupted is not None:
        raise interrupted


@app.command()
def sim(
    args: list[str] = typer.Argument(..., metavar="[SCRIPT] VIDEO",
                                     help="An OpenMV script and the video (file, image pattern "
                                          "or directory) it sees; with --profile, only VIDEO."),
    frames: int = typer.Option(None, "--frames", min=0, help="Stop after N snapshots (the "
                                                             "script's camera set-up included)."),
    profile: str = typer.Option(None, "--profile", help="Run the main.py rendered from this "
                                                        "profile instead of a SCRIPT."),
    fps: float = typer.Option(None, "--fps", min=0.1, help="The video's frame rate in camera "
                                                           "time (default: the file's, else 30)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON report on stdout "
                                                       "instead of the script's output: "
                                                       "every line it printed is in it, with "
                                                       "the source frame it was printed at."),
) -> None:
    """Run a camera script on video frames in the emulator (no camera, no serial link) and
    print what it prints."""
    from balloon_cli.firmware.sim import sim as run_sim

    if len(args) > 2:
        raise _usage("too many arguments: expected [SCRIPT] VIDEO")
    if len(args) == 2:
        script, video = args
    elif profile:
        script, video = None, args[0]
    else:
        raise _usage("missing SCRIPT: pass SCRIPT VIDEO, or --profile P VIDEO")

    def on_output(text: str) -> None:
        if not as_json:  # with --json, the lines are in the JSON (each with its frame)
            sys.stdout.write(text)
            sys.stdout.flush()

    result = run_sim(script, video, frames=frames, profile=profile, fps=fps, on_output=on_output)
    summary = {"stopped": result.stopped, "snapshots": result.snapshots,
               "camera_ms": result.camera_ms, "seconds": result.seconds, "fps": result.fps,
               "first_source_frame": result.source_frames[0] if result.source_frames else None,
               "video_frames": result.video_frames,
               "lines": [{"text": line.text, "source_frame": line.source_frame,
                          "snapshots": line.snapshots} for line in result.lines]}
    if as_json:
        console.out.print_json(json.dumps(summary))
    else:
        console.err.print(f"sim: {result.snapshots} snapshots in {result.seconds:.2f} s "
                           f"({result.fps:.1f}/s), {result.camera_ms / 1000:.1f} s of camera "
                           f"time; stopped: {result.stopped}", markup=False)
    if result.stopped == "exception":
        sys.stdout.write(result.traceback)
        sys.stdout.flush()
        console.error("the script raised " + result.traceback.strip().splitlines()[-1])
        raise typer.Exit(1)
