"""The per-frame line and `balloon monitor`: parsing, garbage, resets, a camera that vanishes."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli.device import open_transport
from balloon_cli.device.emulator import registry
from balloon_cli.firmware.mainpy import render_main
from balloon_cli.firmware.monitor import (FrameLine, frame_line_body, line_check, monitor,
                                          parse_frame_line, parse_header)
from balloon_cli.firmware.sim import run_script

from .clips import frame_lines, green

_uids = itertools.count(0x200)


def line(body: str) -> str:
    return f"{body},{line_check(body)}"


def test_parse_a_tracking_and_an_empty_frame():
    f = parse_frame_line(line("F,7,100,1,101.70848774147935,57.2,2.8954445360088203,104,39,13,"
                              "13,94.80574363239771"))
    assert f == FrameLine(7, 100, True, 101.70848774147935, 57.2, 2.8954445360088203,
                          (104, 39, 13, 13), 94.80574363239771)
    assert parse_frame_line(line("F,0,,0,,,,,,,,")) == FrameLine(0, None, False, None, None,
                                                                  None, None, None)
    legacy = parse_frame_line(line("F,3,98,1,118,80,2,,,,,"))
    assert (legacy.x, legacy.y, legacy.radius, legacy.box) == (118, 80, 2, None)
    assert isinstance(legacy.x, int)


@pytest.mark.parametrize("text", [
    "F,7,100,1,1.0,2.0,3.0,1,2,3,4,5.0,0",  # wrong check
    line("F,7,100,1,1.0,2.0,3.0,1,2,3,4"),  # a field missing
    line("F,7,100,0,1.0,2.0,3.0,,,,,"),  # values while not tracking
    line("F,7,100,1,,,,,,,,"),  # tracking without a position
    line("F,7,100,2,,,,,,,,"),  # bad flag
    line("F,7,x,0,,,,,,,,"), line("F,7,100,1,1.0,2.0,nan,,,,,"),
    line("F,7,100,0,,,,1.5,2,3,4,5.0"), line("S,7,100,0,,,,,,,,"),
    "", "F,", "BALLOON-MAIN {}", "garbage\x00F,1",
])
def test_garbled_lines_are_refused(text):
    assert parse_frame_line(text) is None


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=120))
def test_parser_never_crashes_on_junk(text):
    result = parse_frame_line(text)
    assert result is None or isinstance(result, FrameLine)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(0, 10**6), dt=st.one_of(st.none(), st.integers(0, 10**5)),
       xy=st.one_of(st.none(), st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3),
                                         st.floats(0, 1e3)),
                    st.tuples(st.integers(-999, 999), st.integers(-999, 999),
                              st.integers(0, 99))),
       box=st.one_of(st.none(), st.tuples(st.integers(0, 320), st.integers(0, 240),
                                          st.integers(1, 320), st.integers(1, 240))),
       score=st.floats(0, 1e5))
def test_the_camera_format_round_trips(n, dt, xy, box, score):
    tracking = xy is not None
    x, y, r = xy if tracking else (None, None, None)
    body = frame_line_body(n, dt, tracking, x, y, r, box, score if box else None)
    f = parse_frame_line(line(body))
    assert f == FrameLine(n, dt, tracking, x, y, r, box, score if box else None)
    assert frame_line_body(f.n, f.dt_ms, f.tracking, f.x, f.y, f.radius, f.box, f.score) == body


def test_a_single_flipped_bit_is_caught():
    good = line("F,12,100,1,118.25,80.5,2.5,104,39,13,13,94.8")
    for i in range(len(good)):
        for bit in range(7):
            bad = good[:i] + chr(ord(good[i]) ^ (1 << bit)) + good[i + 1:]
            f = parse_frame_line(bad)
            assert f is None or f == parse_frame_line(good), bad


def test_header():
    assert parse_header("BALLOON-MAIN {'format': 1, 'profile': 'g'}") == {"format": 1,
                                                                          "profile": "g"}
    assert parse_header("BALLOON-MAIN {'format'") is None


# -- against the emulated camera ------------------------------------------------------------
def camera_with_main_py(tmp_path: Path, video, profile=None, **options) -> tuple[str, str]:
    """A board whose /flash already holds our main.py, so it runs from power-on."""
    flash_dir = tmp_path / f"flash{next(_uids)}"
    flash_dir.mkdir()
    (flash_dir / "main.py").write_text(render_main(profile or green()), encoding="utf-8")
    uid = f"3E00310019513330323{next(_uids):05X}"
    query = "&".join([f"video={video}", "fps=10", f"flash={flash_dir}", f"uid={uid}"] +
                     [f"{k}={v}" for k, v in options.items()])
    return f"emu://nicla?{query}", uid


@pytest.fixture(scope="module")
def reference(disc_mp4):
    """The clean per-frame lines of main.py on the clip, by frame number (from `sim`)."""
    result = run_script(render_main(green()), disc_mp4, frames=22 + 120, fps=10)
    return {f.n: f for f in map(parse_frame_line, frame_lines(result.output))}


def test_monitor_reads_frames_without_stopping_main_py(tmp_path, disc_mp4, reference):
    url, uid = camera_with_main_py(tmp_path, disc_mp4)
    texts, frames = [], []
    with open_transport(url, enter_raw=False) as transport:
        result = monitor(transport, max_frames=30, on_frame=lambda f, s: frames.append(f),
                         on_text=lambda t, s: texts.append(t))
        assert registry.find(uid).boots == 1  # nothing reset or interrupted it
    assert result.stopped == "frames" and result.stats.frames == 30 and result.stats.garbled == 0
    assert all(f == reference[f.n] for f in frames)
    assert result.stats.fps == pytest.approx(10.0)
    # main.py prints its header after the sensor's set-up, well after the port is attached
    # (the port appears when main.py starts; the header comes ~25 ms later here)
    assert result.stats.header is not None
    assert result.stats.header["profile"] == "green"


@pytest.mark.parametrize("faults", [{"garbage": 0.003, "corrupt": 0.001, "seed": 5},
                                    {"drop": 0.003, "seed": 2}], ids=["garbage", "drop"])
def test_monitor_survives_garbage_and_counts_it(tmp_path, disc_mp4, reference, faults):
    url, _ = camera_with_main_py(tmp_path, disc_mp4, **faults)
    frames = []
    with open_transport(url, enter_raw=False) as transport:
        result = monitor(transport, max_frames=60, on_frame=lambda f, s: frames.append(f))
    assert result.stats.frames == 60 and result.stats.garbled > 0
    assert all(f == reference[f.n] for f in frames)  # a garbled line never gives wrong values


def test_monitor_reconnects_after_a_reset(tmp_path, disc_mp4, reference):
    url, uid = camera_with_main_py(tmp_path, disc_mp4)
    seen = []

    def on_frame(frame, stats):
        seen.append(frame.n)
        if stats.frames == 10:
            registry.find(uid).request_hard_reset()  # the reset button

    with open_transport(url, enter_raw=False) as transport:
        result = monitor(transport, max_frames=25, on_frame=on_frame)
    assert result.stats.reconnects == 1 and result.stats.restarts == 1
    restart = next(i for i in range(1, len(seen)) if seen[i] < seen[i - 1])
    assert seen[restart] < 10 and result.stats.frames == 25


def test_monitor_reconnects_when_the_cable_is_cut(tmp_path, disc_mp4):
    url, _ = camera_with_main_py(tmp_path, disc_mp4, disconnect_after=2000)
    with open_transport(url, enter_raw=False) as transport:
        result = monitor(transport, max_frames=60)
    assert result.stopped == "frames" and result.stats.reconnects >= 2


def test_monitor_reports_a_camera_that_is_gone(tmp_path, disc_mp4):
    url, uid = camera_with_main_py(tmp_path, disc_mp4, keep=1)
    open_transport(url, enter_raw=False).close()  # power it on; it stays on (keep=1)

    def on_frame(frame, stats):
        if stats.frames == 3:
            registry.find(uid).power_off()  # unplugged for good

    # attach by serial number: reopening the creating URL would power on a new board
    with open_transport(f"emu://nicla?serial={uid}", enter_raw=False) as transport:
        result = monitor(transport, on_frame=on_frame, reconnect_timeout=0.3)
    assert result.stopped == "disconnected" and result.stats.frames == 3
    assert "did not come back within 0.3 s" in str(result.error)


def test_cli_monitor_json_lines(cli, tmp_path, disc_mp4, reference):
    url, _ = camera_with_main_py(tmp_path, disc_mp4)
    r = cli("monitor", "--port", url, "--frames", "5", "--json")
    assert r.exit_code == 0, r.stderr
    objects = [json.loads(text) for text in r.stdout.splitlines()]
    frames = [o for o in objects if o["type"] == "frame"]
    assert len(frames) == 5 and objects[-1]["type"] == "summary"
    assert objects[-1]["frames"] == 5 and objects[-1]["stopped"] == "frames"
    for o in frames:
        assert o == {"type": "frame", **reference[o["n"]].to_dict(), "target": 0}


def test_cli_monitor_summary_line(cli, tmp_path, disc_mp4):
    url, _ = camera_with_main_py(tmp_path, disc_mp4)
    r = cli("monitor", "--port", url, "--frames", "12")
    assert r.exit_code == 0, r.stderr
    assert r.stdout.strip() == ("12 frames, 10.0 fps; 0 garbled lines skipped; 0 reconnects; "
                                "stopped: frames")


def test_a_format_1_main_py_from_an_older_balloon_is_still_read():
    """Its lines carry the byte sum; the header says format 1, and the monitor follows it."""
    from balloon_cli.firmware.monitor import MonitorStats, _handle_line

    body = "F,3,100,0,,,,,,,,"
    old = f"{body},{sum(body.encode()) & 0xFFFF}"
    assert parse_frame_line(old) is None            # not a CRC-16
    assert parse_frame_line(old, 1) is not None
    stats = MonitorStats()
    _handle_line("BALLOON-MAIN {'format': 1, 'profile': 'g', 'width': 240, 'height': 160, "
                 "'legacy': False}", stats, None, None)
    _handle_line(old, stats, None, None)
    assert stats.frames == 1 and stats.garbled == 0


def test_monitor_gives_up_after_reconnects_in_a_row_without_a_frame(monkeypatch):
    """A link that keeps dropping with no frame between: it says so each time (a callback)
    and gives up after MAX_RECONNECTS, with an error, instead of looping for ever."""
    from balloon_cli.device import ConnectionLost
    from balloon_cli.firmware import monitor as monitor_module

    def dropped(self, timeout=0.2):
        raise ConnectionLost("gone")

    monkeypatch.setattr(monitor_module.LineReader, "__init__", lambda self, t: None)
    monkeypatch.setattr(monitor_module.LineReader, "read_lines", dropped)
    monkeypatch.setattr(monitor_module.LineReader, "reconnect", lambda self, timeout: None)
    attempts = []
    result = monitor_module.monitor(object(), on_reconnect=attempts.append)
    assert attempts == list(range(1, monitor_module.MAX_RECONNECTS + 1))
    assert result.stopped == "disconnected" and result.stats.reconnects == 5
    assert "dropped the link 5 times in a row" in str(result.error)
