"""`balloon monitor` over USB says once when the open port brings no frame line: the camera
sits at the REPL, or its main.py is not the detector."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from balloon_cli.device import open_transport
from balloon_cli.firmware import monitor as monitor_module
from balloon_cli.firmware.mainpy import render_main
from balloon_cli.firmware.monitor import MonitorStats, monitor, silence_hint

from .clips import green

_uids = itertools.count(0x700)


@pytest.fixture(autouse=True)
def short_silence(monkeypatch):
    """0.4 s instead of 3 s, so each test waits a second, not ten."""
    monkeypatch.setattr(monitor_module, "SILENT_S", 0.4)


def camera(tmp_path: Path, main_py: str | None, video: Path | None = None) -> str:
    """A board whose /flash holds `main_py` (None: no main.py, it boots to the REPL)."""
    flash_dir = tmp_path / f"flash{next(_uids)}"
    flash_dir.mkdir()
    if main_py is not None:
        (flash_dir / "main.py").write_text(main_py, encoding="utf-8")
    uid = f"3E00310019513330323{next(_uids):05X}"
    query = [f"flash={flash_dir}", f"uid={uid}", "fps=10"] + ([f"video={video}"] if video else [])
    return "emu://nicla?" + "&".join(query)


#: A main.py that is not the detector: it prints, but no frame lines.
OTHER_SCRIPT = "import time\nwhile True:\n    print('hello from my own script')\n    " \
               "time.sleep_ms(50)\n"


@pytest.mark.parametrize("main_py, says", [
    (None, "no frame line for 0.4 s"),
    (OTHER_SCRIPT, "no frame line for 0.4 s, "),
], ids=["no-main-py", "another-script"])
def test_an_open_port_without_frame_lines_is_reported_once(tmp_path, main_py, says):
    hints = []
    with open_transport(camera(tmp_path, main_py), enter_raw=False) as transport:
        result = monitor(transport, duration_s=1.5, on_silent=hints.append)
    assert result.stopped == "duration" and result.stats.frames == 0
    assert len(hints) == 1                            # once, though silent three times as long
    assert hints[0].startswith(says)
    assert hints[0].endswith("is main.py the detector? (balloon flash --profile P)")
    if main_py is not None:
        assert result.stats.other > 0 and " other lines: " in hints[0]


def test_the_detector_is_not_reported(tmp_path, disc_mp4):
    hints = []
    with open_transport(camera(tmp_path, render_main(green()), disc_mp4),
                        enter_raw=False) as transport:
        # the emulator's first detector frame can take longer than the shortened 0.4 s
        # (imports, first compilations); once frames flow, none is reported
        monitor(transport, max_frames=3)
        result = monitor(transport, duration_s=1.2, on_silent=hints.append)
    assert result.stats.frames > 10 and hints == []


def test_the_hint_says_what_came_instead():
    stats = MonitorStats()
    fix = "is main.py the detector? (balloon flash --profile P)"
    assert silence_hint(stats) == f"no frame line for 0.4 s (nothing at all from the camera): {fix}"
    assert silence_hint(stats, "MicroPython v1.22; Arduino Nicla Vision\r\n>>> ") == (
        f"no frame line for 0.4 s: the camera is at the REPL prompt, main.py is not running; "
        f"{fix}")
    stats.garbled = 7
    assert silence_hint(stats) == (f"no frame line for 0.4 s, 7 garbled lines: check the USB "
                                   f"cable; if it is fine, {fix}")
    stats.other = 2
    assert silence_hint(stats) == f"no frame line for 0.4 s, 2 other lines: {fix}"


def test_cli_monitor_warns_once_on_a_silent_port(cli, tmp_path):
    r = cli("monitor", "--port", camera(tmp_path, OTHER_SCRIPT), "--duration", "1.2")
    assert r.exit_code == 0, r.stderr
    warnings = [x for x in r.stderr.splitlines() if x.startswith("balloon: warning: no frame "
                                                                 "line for")]
    assert len(warnings) == 1 and warnings[0].endswith(
        "is main.py the detector? (balloon flash --profile P)")
