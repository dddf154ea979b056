from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli import profile as P
from balloon_cli.firmware.gains import render_script as gains_script
from balloon_cli.firmware.sample import render_script as sample_script
from balloon_cli.firmware.templates import FirmwareError, py_literal, read_marker, render, \
    validate_micropython


def test_py_literal_embeds_plain_data_only():
    assert py_literal({"a": [1, 2.5, None, True, "x'\"\n"]}) == repr({"a": [1, 2.5, None, True,
                                                                           "x'\"\n"]})
    for bad in (float("nan"), object(), {1: 2}, [float("inf")]):
        with pytest.raises(FirmwareError):
            py_literal(bad)


def test_a_hostile_string_renders_as_data(tmp_path: Path):
    (tmp_path / "t.py.j2").write_text("NAME = {{ name|py }}\n")
    evil = "x'); import os; os.remove('main.py'); ('"
    source = render("t.py.j2", directory=tmp_path, name=evil)
    namespace: dict = {}
    exec(compile(source, "t.py", "exec"), namespace)  # noqa: S102 - the point of the test
    assert namespace["NAME"] == evil and "os" not in namespace


def test_missing_values_and_templates_fail_clearly(tmp_path: Path):
    (tmp_path / "t.py.j2").write_text("X = {{ missing|py }}\n")
    with pytest.raises(FirmwareError, match="rendering t.py.j2: 'missing' is undefined"):
        render("t.py.j2", directory=tmp_path)
    with pytest.raises(FirmwareError, match="camera script template nope.py.j2 not found"):
        render("nope.py.j2", directory=tmp_path)


def test_validate_micropython_reports_line():
    validate_micropython("x = 1\nprint(x)\n", "ok.py")
    with pytest.raises(FirmwareError) as info:
        validate_micropython("x = 1\ndef f(:\n", "bad.py")
    assert str(info.value).startswith("bad.py is not valid MicroPython: ")
    assert 'line 2' in str(info.value)


def test_read_marker():
    out = "WARNING: x\nBALLOON-GAINS {'a': 1}\n"
    assert read_marker(out, "BALLOON-GAINS") == {"a": 1}
    assert read_marker("BALLOON-GAINS {'a': 1", "BALLOON-GAINS") is None
    assert read_marker("", "BALLOON-GAINS") is None


@pytest.mark.parametrize("framesize", sorted(P.FRAMESIZES))
def test_shipped_camera_scripts_render_and_compile(framesize):
    profile = P.Profile(profile=P.ProfileInfo("x"), camera=P.Camera(framesize=framesize))
    gains = gains_script(profile, settle_s=1.5, lock_s=0.5)
    assert "cam_frames(1500)" in gains and "cam_frames(500)" in gains
    assert repr(framesize) in gains
    locked = profile.with_gains(P.Gains(1250, 85, 1, 2, 84, 64, 88, 72, 56, 56, 40, 0))
    for side in ("left", "center", "right"):
        src = sample_script(locked, side, frames=10)
        assert "FRAMES = 10" in src and "'r_gain': 84" in src
    with pytest.raises(Exception, match="--side 'up' is invalid"):
        sample_script(profile, "up")
