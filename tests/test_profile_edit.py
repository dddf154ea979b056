"""`balloon profile set`: single values changed, validated, the rest of the file kept."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from balloon_cli import profile as P
from balloon_cli.profile_edit import parse_value, set_file, set_keys

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def green(tmp_path) -> Path:
    path = tmp_path / "g.toml"
    shutil.copy(REPO / "profiles" / "green.toml", path)
    return path


def test_values_are_toml_or_strings():
    assert parse_value("2.5") == 2.5 and parse_value("true") is True
    assert parse_value('"QVGA"') == "QVGA" and parse_value("QVGA") == "QVGA"
    assert parse_value("[1, 2]") == [1, 2]


def test_set_the_robot_link_and_back(green):
    before = green.read_text()
    new = set_file(green, ["output.uart=on", "output.uart.baud=921600", "output.usb=false"])
    assert new.output == P.Output(usb=False, uart=P.Uart(baud=921600))
    assert P.load(green) == new
    assert green.read_text().startswith(before.split("[colour]")[0])   # header comments kept
    set_file(green, ["output.uart=off", "output.usb=true"])
    assert green.read_text() == before


def test_detector_values_and_the_active_target(tmp_path):
    path = tmp_path / "b.toml"
    shutil.copy(REPO / "profiles" / "balloons.toml", path)
    new = set_file(path, ["detector.sensitivity=2.2", "colour.active=purple",
                          "camera.framesize=QVGA"])
    assert new.detector.sensitivity == 2.2 and new.active_name == "purple"
    assert new.camera.framesize == "QVGA" and P.load(path) == new
    assert new.require_colour("green") == P.load_named("green").colour


def test_l_ceiling_of_one_target_or_of_each(green, tmp_path):
    new = set_file(green, ["colour.l_mean_max=0"])
    assert new.colour.l_mean_max == 0 and "l_mean_max" not in green.read_text()
    assert new.colour == P.Colour(**{**P.load_named("green").colour.__dict__, "l_mean_max": 0})
    path = tmp_path / "b.toml"
    shutil.copy(REPO / "profiles" / "balloons.toml", path)
    new = set_file(path, ["colour.targets.purple.l_mean_max=55", "colour.l_mean_max=70"])
    assert new.require_colour("purple").l_mean_max == 55
    assert new.require_colour("green").l_mean_max == 70   # the active target
    assert P.load(path) == new


@pytest.mark.parametrize("item,message", [
    ("colour.l_mean_max=101", "colour.l_mean_max = 101 is invalid"),
    ("colour.targets.red.l_mean_max=50", "unknown key colour.targets.red.l_mean_max"),
    ("detector.nope=1", "unknown key detector.nope"),
    ("detector.sensitivity=x", "detector.sensitivity = 'x' is invalid: must be a number"),
    ("colour.mean=[1, 2]", "colour.mean cannot be set"),
    ("colour.active=purple", "colour.active needs a profile with several targets"),
    ("output.uart.baud=9600", "output.uart is off"),
    ("output.uart.baud", "expected KEY=VALUE"),
    ("output.usb=false", "must send somewhere"),
    ("output.uart=maybe", "use on or off"),
    ("wings.span=2", "unknown section 'wings'"),
])
def test_bad_assignments_are_refused_and_nothing_is_written(green, item, message):
    before = green.read_text()
    with pytest.raises(P.ProfileError, match=message.replace("[", r"\[").replace("(", r"\(")):
        set_file(green, [item])
    assert green.read_text() == before


def test_set_keys_says_which_sections_changed():
    _, changed = set_keys(P.load_named("green"), ["tracker.q=2.0", "output.uart=on"])
    assert changed == {"tracker", "output"}


def test_cli_profile_set(cli, green):
    r = cli("profile", "set", str(green), "output.uart=on", "output.uart.format=line")
    assert r.exit_code == 0 and "set output.uart=on" in r.stdout
    assert P.load(green).output.uart == P.Uart(format="line")
    r = cli("profile", "set", str(green), "output.uart.format=morse")
    assert r.exit_code == 1
    assert "output.uart.format = 'morse' is invalid: must be one of binary, line" in r.stderr
