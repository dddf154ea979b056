"""The camera side of `balloon view` and `balloon sample --cells`: stream, per frame, the A/B
means of every cell of the sampling grid and (for the viewer) the frame as a JPEG.

The camera runs ``firmware_templates/view.py.j2`` with the profile's frame size, FOV and
locked gains and prints two checked lines per frame::

    G,<frame>,<ms>,<a r0c0>,<b r0c0>,...,<a rNcM>,<b rNcM>,<check>   every cell, row-major
    J,<frame>,<ms>,<len>,<base64 JPEG>,<check>                        record.py's frame line

The grid is the seed's sampling grid (:data:`balloon_cli.firmware.sample.GRID_ROWS` x
``GRID_COLS``, 21 x 28), each cell's ``get_statistics(roi=cell)`` means as ``sample.py``
measures its 3 x 3 block; ``<check>`` is the CRC-16 of the line's bytes before it
(:mod:`balloon_cli.firmware.linecheck`). A line that fails its check is dropped and counted.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from balloon_cli.device.session import StopStream, stream_script
from balloon_cli.errors import BalloonError
from balloon_cli.firmware import templates
from balloon_cli.firmware.linecheck import crc16, marked_value
from balloon_cli.firmware.record import DEFAULT_QUALITY, QUALITY_RANGE, parse_frame_line
from balloon_cli.firmware.sample import GRID_COLS, GRID_ROWS
from balloon_cli.profile import Profile

HEADER_MARKER = "BALLOON-VIEW"


class ViewError(BalloonError):
    """Viewer or cell-sampling options that cannot work."""


@dataclass(frozen=True, eq=False)
class GridFrame:
    """One frame's A/B cell means as the camera computed them.

    Attributes:
        frame: the camera's frame counter (0-based).
        t_ms: camera milliseconds since streaming started.
        ab: ``rows`` tuples of ``cols`` (a, b) integer means (LAB A/B units), row-major.
    """

    frame: int
    t_ms: int
    ab: tuple[tuple[tuple[int, int], ...], ...]

    @property
    def rows(self) -> int:
        return len(self.ab)

    @property
    def cols(self) -> int:
        return len(self.ab[0]) if self.ab else 0


@dataclass(frozen=True)
class ViewHeader:
    """The ``BALLOON-VIEW {...}`` header: frame size, cell size and grid of the session."""

    width: int
    height: int
    cell_wh: tuple[int, int]
    rows: int
    cols: int


def format_grid_line(frame: GridFrame) -> bytes:
    """The ``G,...`` line the camera prints for `frame` (without the newline); tests use it."""
    values = [frame.frame, frame.t_ms] + [v for row in frame.ab for cell in row for v in cell]
    body = ("G," + ",".join(str(v) for v in values)).encode()
    return body + b",%d" % crc16(body)


def parse_grid_line(line: bytes, rows: int = GRID_ROWS, cols: int = GRID_COLS
                    ) -> GridFrame | None:
    """Parse one ``G,...`` line of a `rows` x `cols` grid; None if torn or garbled."""
    text = line.strip()
    body, sep, check = text.rpartition(b",")
    if not sep or not check.isdigit() or len(check) > 5 or crc16(body) != int(check):
        return None
    parts = body.split(b",")
    if len(parts) != 3 + 2 * rows * cols or parts[0] != b"G":
        return None
    try:
        values = [int(p) for p in parts[1:]]
    except ValueError:
        return None
    n, t_ms, cells = values[0], values[1], values[2:]
    if n < 0 or t_ms < 0 or not all(-128 <= v <= 127 for v in cells):
        return None
    ab = tuple(tuple((cells[2 * (r * cols + c)], cells[2 * (r * cols + c) + 1])
                     for c in range(cols)) for r in range(rows))
    return GridFrame(frame=n, t_ms=t_ms, ab=ab)


def parse_header(line: bytes) -> ViewHeader | None:
    """The header of a view session, or None if `line` is not one (or is garbled)."""
    d = marked_value(line.strip().decode("utf-8", "replace"), HEADER_MARKER)
    if not isinstance(d, dict):
        return None
    try:
        header = ViewHeader(width=int(d["width"]), height=int(d["height"]),
                            cell_wh=(int(d["cell"][0]), int(d["cell"][1])),
                            rows=int(d["rows"]), cols=int(d["cols"]))
    except (ValueError, TypeError, KeyError, IndexError):
        return None
    return header


def render_script(profile: Profile, *, jpeg: bool = True, quality: int = DEFAULT_QUALITY,
                  frames: int = 0, duration_s: float = 0) -> str:
    """The camera script of one view (or cell-sampling) session (validated MicroPython).

    Args:
        jpeg: also send each frame as a JPEG (the viewer); False: only the cell means.
        quality: the JPEG quality (1-100).
        frames, duration_s: stop after this many frames / seconds of camera time (0: never).
    """
    lo, hi = QUALITY_RANGE
    if not lo <= quality <= hi:
        raise ViewError(f"--quality must be {lo}..{hi}, got {quality}")
    if frames < 0 or duration_s < 0:
        raise ViewError("--frames and --duration must be >= 0")
    gains = profile.camera.gains
    source = templates.render(
        "view.py.j2", framesize=profile.camera.framesize, fov_wide=profile.camera.fov_wide,
        grid_rows=GRID_ROWS, grid_cols=GRID_COLS, jpeg=bool(jpeg), quality=int(quality),
        frames=int(frames), duration_ms=int(round(duration_s * 1000)),
        gains=None if gains is None else {k: getattr(gains, k) for k in gains.__dataclass_fields__},
    )
    templates.validate_micropython(source, "view.py")
    return source


@dataclass(frozen=True, eq=False)
class ViewFrame:
    """One frame of a view session: its cell means and (when sent) its JPEG bytes."""

    header: ViewHeader
    grid: GridFrame
    jpeg: bytes | None


@dataclass(frozen=True)
class StreamEnd:
    """How a view stream ended.

    Attributes:
        frames: complete frames handed on.
        garbled: lines that failed their check (dropped).
        stopped: ``done``, ``interrupted``, ``disconnected`` or ``stopped``.
        error: the device error that ended it, if any.
    """

    frames: int
    garbled: int
    stopped: str
    error: BalloonError | None = None


def stream_view(transport, profile: Profile, on_frame: Callable[[ViewFrame], None], *,
                jpeg: bool = True, quality: int = DEFAULT_QUALITY, frames: int = 0,
                duration_s: float = 0, stop: threading.Event | None = None) -> StreamEnd:
    """Run the view script on the camera and hand on every frame that arrives intact.

    With `jpeg`, a frame is handed on once both its lines arrived (a frame whose JPEG was
    garbled is dropped); without, after its ``G,`` line. Stops when the script ends, on
    Ctrl-C, when `stop` is set (the camera's script is interrupted) or when the link drops;
    an exception from `on_frame` other than :class:`StopStream` propagates after the
    camera's script is interrupted.

    Example:
        >>> with open_transport("emu://nicla") as t:                     # doctest: +SKIP
        ...     end = stream_view(t, profile, print, frames=3)
    """
    script = render_script(profile, jpeg=jpeg, quality=quality, frames=frames,
                           duration_s=duration_s)
    w, h = profile.camera.resolution_wh
    state = {"header": ViewHeader(w, h, (w // GRID_COLS, h // GRID_ROWS), GRID_ROWS, GRID_COLS),
             "grid": None, "frames": 0, "garbled": 0}
    failures: list[BaseException] = []

    def hand_on(frame: ViewFrame) -> None:
        state["frames"] += 1
        try:
            on_frame(frame)
        except StopStream:
            raise
        except Exception as exc:  # noqa: BLE001 - re-raised after the camera is stopped
            failures.append(exc)
            raise StopStream() from None

    def on_line(line: bytes) -> None:
        if stop is not None and stop.is_set():
            raise StopStream()
        text = line.strip()
        if not text or text.startswith((b"WARNING", b"BALLOON-DONE")):
            return
        if text.startswith(HEADER_MARKER.encode()):
            header = parse_header(text)
            if header is not None:
                state["header"] = header
            return
        header = state["header"]
        if text.startswith(b"G,"):
            grid = parse_grid_line(text, header.rows, header.cols)
            if grid is None:
                state["garbled"] += 1
                state["grid"] = None
            elif jpeg:
                state["grid"] = grid
            else:
                hand_on(ViewFrame(header, grid, None))
            return
        picture = parse_frame_line(text, 2, "crc16")  # record's format 2, CRC-16 check
        grid = state["grid"]
        state["grid"] = None
        if picture is None or picture.raw:
            state["garbled"] += 1
            return
        if grid is not None and grid.frame == picture.frame:
            hand_on(ViewFrame(header, grid, picture.data))

    stopped, error = stream_script(transport, script, on_line, keep_output=False)
    if failures:
        raise failures[0]
    return StreamEnd(frames=state["frames"], garbled=state["garbled"], stopped=stopped,
                     error=error)
