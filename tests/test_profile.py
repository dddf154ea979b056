from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli import profile as P
from balloon_cli.errors import OutputError, ProfileError

COLOUR = P.Colour(mean=(-23.0, 15.0), covariance=((34.0, -32.5), (-32.5, 55.0)), epsilon=0.2,
                  n_samples=100, sources=(P.Source("g.txt", "a" * 64),))
GAINS = P.Gains(exposure=1250, global_gain=85, pre_gain=1, post_gain=2, r_gain=84, g_gain=64,
                b_gain=88, saturation=72, saturation_cb=56, saturation_cr=56, contrast=40,
                luma_offset=0)


def test_defaults_are_the_seed_numbers():
    p = P.Profile.new("green")
    d, t = p.detector, p.tracker
    assert (p.profile.schema_version, p.profile.legacy) == (1, False)
    assert (p.camera.board, p.camera.framesize, p.camera.resolution_wh) == \
        ("nicla-vision", "HQVGA", (240, 160))
    assert (d.grid_rows, d.grid_cols, d.sensitivity, d.threshold_factor, d.decay) == \
        (12, 18, 2.7, 0.35, 0.7)
    assert (d.close, d.open, d.pixels_threshold, d.area_threshold, d.merge) == (2, 2, 50, 50, True)
    assert (d.aspect_min, d.aspect_max, d.solidity_min, d.near_radius, d.near_boost) == \
        (0.5, 2.0, 0.4, 20.0, 1.8)
    assert d.elongation_max == 0.8  # the seed's 2.0 rejects nothing; see legacy below
    assert P.Profile.new("old", legacy=True).detector.elongation_max == 2.0
    assert d.threshold == pytest.approx(0.35 / 2.7)
    assert (t.dt, t.q, t.r, t.vel_alpha, t.vel_decay, t.pos_smooth_alpha, t.max_cov_trace) == \
        (0.025, 3.0, 10.0, 0.6, 0.98, 0.8, 400.0)
    assert p.colour is None and p.camera.gains is None


def test_round_trip_full_profile():
    p = P.Profile.new("green").with_colour(COLOUR).with_gains(GAINS)
    text = P.dumps(p)
    assert P.loads(text) == p
    assert "[camera.gains]" in text and "[[colour.sources]]" in text


def test_precision_is_derived_from_covariance_plus_epsilon():
    expected = np.linalg.inv(np.array(COLOUR.covariance) + 0.2 * np.eye(2))
    np.testing.assert_array_equal(np.array(COLOUR.precision), expected)
    # A stale precision in the file is ignored: it is always recomputed.
    text = P.dumps(P.Profile.new("g").with_colour(COLOUR))
    stale = text.replace("precision = [[", "precision = [[999.0, 0.0], [0.0, 999.0]] # [[", 1)
    assert P.loads(stale).colour.precision == COLOUR.precision


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("detector", "decay", 1.5, "detector.decay = 1.5 is invalid: must be a number in [0, 1]"),
        ("detector", "sensitivity", 0, "detector.sensitivity = 0 is invalid: must be a number > 0"),
        ("detector", "grid_rows", 2.5, "detector.grid_rows = 2.5 is invalid: must be an integer"),
        ("detector", "merge", 1, "detector.merge = 1 is invalid: must be true or false"),
        ("tracker", "vel_alpha", -0.1,
         "tracker.vel_alpha = -0.1 is invalid: must be a number in [0, 1]"),
        ("camera", "framesize", "VGA",
         "camera.framesize = 'VGA' is invalid: must be one of HQVGA (240x160), QVGA (320x240)"),
        ("profile", "schema_version", 0,
         "profile.schema_version = 0 is invalid: must be an integer in [1, 1]"),
    ],
)
def test_validation_names_key_value_and_allowed(section, key, value, message):
    data = P.to_dict(P.Profile.new("x"))
    data[section][key] = value
    with pytest.raises(ProfileError) as info:
        P.from_dict(data)
    assert str(info.value) == message


def test_covariance_must_be_symmetric_and_positive():
    with pytest.raises(ProfileError, match=r"colour.covariance = .* must be symmetric"):
        P.Colour(mean=(0, 0), covariance=((1, 0.5), (0.4, 1)))
    with pytest.raises(ProfileError, match="must be positive semi-definite"):
        P.Colour(mean=(0, 0), covariance=((1, 2), (2, 1)))
    with pytest.raises(ProfileError, match=r"covariance \+ epsilon\*I must be positive definite"):
        P.Colour(mean=(0, 0), covariance=((1, 1), (1, 1)), epsilon=0)
    with pytest.raises(ProfileError, match=r"colour.mean = .* must be two finite numbers"):
        P.Colour(mean=(float("nan"), 0), covariance=((1, 0), (0, 1)))


def test_grid_must_fit_the_frame():
    with pytest.raises(ProfileError) as info:
        P.Profile(profile=P.ProfileInfo("x"), detector=P.Detector(grid_rows=200))
    assert str(info.value) == ("detector.grid_rows = 200 is invalid: the 200x18 grid does not fit "
                               "the HQVGA frame (240x160): cells must be at least 1 pixel")
    # The same grid fits a QVGA frame.
    P.Profile(profile=P.ProfileInfo("x"), camera=P.Camera(framesize="QVGA"),
              detector=P.Detector(grid_rows=200))


def test_threshold_must_stay_below_one():
    with pytest.raises(ProfileError, match="threshold_factor / sensitivity must be < 1"):
        P.Detector(sensitivity=0.3, threshold_factor=0.35)


def test_unknown_keys_and_sections_are_named():
    text = P.dumps(P.Profile.new("x")).replace("decay = 0.7", "dacay = 0.7")
    with pytest.raises(ProfileError) as info:
        P.loads(text, origin="x.toml")
    assert str(info.value).startswith("x.toml: unknown key detector.dacay (valid keys: grid_rows")
    with pytest.raises(ProfileError, match=r"unknown section \[colours\]"):
        P.from_dict({"profile": {"name": "x"}, "colours": {}})


def test_newer_schema_and_bad_toml():
    with pytest.raises(ProfileError, match="newer than this balloon understands"):
        P.from_dict({"profile": {"name": "x", "schema_version": 99}})
    with pytest.raises(ProfileError, match=r"^x.toml: not valid TOML: "):
        P.loads("[profile\nname = 1", origin="x.toml")


def test_load_errors(tmp_path: Path):
    with pytest.raises(ProfileError) as info:
        P.load(tmp_path / "none.toml")
    assert str(info.value) == (f"profile {tmp_path / 'none.toml'} not found "
                               "(create one with: balloon fit SAMPLES.csv -o NAME)")
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(ProfileError, match="not UTF-8 text"):
        P.load(bad)


def test_atomic_write_keeps_old_file_on_failure(tmp_path: Path, monkeypatch):
    path = tmp_path / "green.toml"
    good = P.Profile.new("green").with_colour(COLOUR)
    P.dump(good, path)
    before = path.read_bytes()

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OutputError, match="No space left on device"):
        P.dump(P.Profile.new("other"), path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["green.toml"]  # no temp file left behind


def test_resolve_names_and_paths(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert P.resolve("green", for_writing=True) == tmp_path / "profiles" / "green.toml"
    assert P.resolve("some/dir/x.toml") == Path("some/dir/x.toml")
    assert P.resolve("x.toml") == Path("x.toml")
    # Not in ./profiles: the example shipped with balloon is used for reading.
    shipped = P.resolve("green")
    assert shipped.name == "green.toml" and P.load(shipped).colour is not None
    with pytest.raises(ProfileError, match=r"profile 'nosuch' not found .*known profiles: .*green"):
        P.resolve("nosuch")


def test_replace_section_text_keeps_other_sections_and_comments():
    text = P.dumps(P.Profile.new("green"))
    text = text.replace("decay = 0.7", "decay = 0.6  # tuned at the arena")
    updated = P.replace_section_text(text, P.Profile.new("green").with_colour(COLOUR), "colour")
    assert "decay = 0.6  # tuned at the arena" in updated
    loaded = P.loads(updated)
    assert loaded.colour == COLOUR and loaded.detector.decay == 0.6


# ----------------------------------------------------------------------------- property tests

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
unit = st.floats(min_value=0, max_value=1, allow_nan=False)


@st.composite
def colours(draw):
    a = draw(st.floats(min_value=1e-3, max_value=1e4))
    c = draw(st.floats(min_value=1e-3, max_value=1e4))
    rho = draw(st.floats(min_value=-0.99, max_value=0.99))
    b = rho * (a * c) ** 0.5
    names = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1,
                    max_size=20)
    sources = draw(st.lists(st.builds(P.Source, names,
                                      st.text("0123456789abcdef", min_size=64, max_size=64)),
                            max_size=3))
    return P.Colour(mean=(draw(finite), draw(finite)), covariance=((a, b), (b, c)),
                    epsilon=draw(st.floats(min_value=0, max_value=10)),
                    n_samples=draw(st.integers(0, 10**9)), sources=tuple(sources))


@st.composite
def profiles(draw):
    name = draw(st.text(st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")),
                        min_size=1, max_size=30).filter(str.strip))
    sens = draw(st.floats(min_value=0.5, max_value=10))
    detector = P.Detector(sensitivity=sens, threshold_factor=draw(st.floats(0.01, 0.49)),
                          decay=draw(unit), close=draw(st.integers(0, 4)),
                          lock_boost=draw(st.booleans()), elongation_max=draw(unit),
                          aspect_min=0.25, aspect_max=draw(st.floats(0.25, 8)))
    tracker = P.Tracker(dt=draw(st.floats(1e-4, 1)), q=draw(st.floats(0, 100)),
                        vel_alpha=draw(unit), pos_smooth_alpha=draw(unit))
    gains = draw(st.none() | st.builds(
        P.Gains, *([st.integers(0, 0x1FFF)] + [st.integers(0, 255)] * 11)))
    camera = P.Camera(framesize=draw(st.sampled_from(sorted(P.FRAMESIZES))), gains=gains)
    target_names = draw(st.lists(st.from_regex(r"[a-z0-9][a-z0-9_-]{0,8}", fullmatch=True),
                                 max_size=3, unique=True))
    targets = tuple(P.Target(n, draw(colours())) for n in target_names)
    uart = draw(st.none() | st.builds(P.Uart, st.just(4), st.sampled_from(P.UART_BAUDS),
                                      st.sampled_from(P.UART_FORMATS)))
    output = P.Output(usb=draw(st.booleans()) if uart else True, uart=uart)
    return P.Profile(profile=P.ProfileInfo(name=name, legacy=draw(st.booleans())),
                     targets=targets, camera=camera, detector=detector, tracker=tracker,
                     output=output, active=draw(st.integers(0, max(0, len(targets) - 1))))


@settings(max_examples=150, deadline=None)
@given(profiles())
def test_property_load_dump_round_trip(p):
    assert P.loads(P.dumps(p)) == p


@settings(max_examples=50, deadline=None)
@given(profiles())
def test_property_round_trip_through_a_file(tmp_path_factory, p):
    path = tmp_path_factory.mktemp("rt") / "p.toml"
    P.dump(p, path)
    assert P.load(path) == p
    assert dataclasses.asdict(P.load(path)) == dataclasses.asdict(p)


def test_renaming_keeps_a_lone_default_target_in_step_with_the_name():
    """A lone target named after its profile follows a rename; so does one whose profile
    name is no valid target name (it is called "target"), so the file keeps its plain
    [colour] table either way."""
    c = P.Colour(mean=(-20.0, 15.0), covariance=((9.0, 0.0), (0.0, 9.0)))
    for old, new, want in (("green", "lime", "lime"), ("my profile", "green", "green"),
                           ("green", "my profile", "target")):
        p = P.Profile.new(old).with_colour(c).renamed(new)
        assert p.target_names == (want,), (old, new)
        assert "targets" not in P.to_dict(p)["colour"]
        assert P.loads(P.dumps(p)) == p
    # a target named otherwise is the user's: kept
    named = P.Profile.new("green").with_colour(c, "purple").renamed("lime")
    assert named.target_names == ("purple",)
