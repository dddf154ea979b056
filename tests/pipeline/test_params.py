"""params_from_profile: a plain, repr-able dict with the profile's numbers."""

from __future__ import annotations

import ast

import pytest

from balloon_cli.errors import ProfileError
from balloon_cli.pipeline import params_from_profile
from balloon_cli.pipeline.params import PARAM_KEYS
from balloon_cli import profile as profiles

from .conftest import make_profile


def _plain(v):
    if isinstance(v, list):
        return all(_plain(x) for x in v)
    return isinstance(v, (bool, int, float))


def test_params_are_plain_and_survive_repr():
    p = params_from_profile(make_profile())
    assert tuple(p) == PARAM_KEYS
    assert all(_plain(v) for v in p.values())
    assert ast.literal_eval(repr(p)) == p


def test_params_numbers():
    p = params_from_profile(make_profile(framesize="QVGA"))
    assert (p["width"], p["height"], p["cell_w"], p["cell_h"]) == (320, 240, 17, 20)
    assert p["threshold"] == pytest.approx(0.35 / 2.7)
    assert p["precision"] == [[1 / 30.2, 0.0], [0.0, 1 / 30.2]]
    h = params_from_profile(make_profile())
    assert (h["width"], h["height"], h["cell_w"], h["cell_h"]) == (240, 160, 13, 13)


def test_legacy_threshold_is_the_seeds_float():
    p = params_from_profile(make_profile(legacy=True))
    assert p["threshold"] == 0.35 * (1.0 / 2.7)


def test_elongation_limit_fixed_by_default_kept_under_legacy():
    assert params_from_profile(make_profile())["elongation_max"] == 0.8
    assert params_from_profile(make_profile(legacy=True))["elongation_max"] == 2.0
    assert params_from_profile(make_profile(elongation_max=0.5))["elongation_max"] == 0.5


def test_profile_without_colour_is_refused():
    with pytest.raises(ProfileError, match="has no \\[colour\\] model"):
        params_from_profile(profiles.Profile.new("bare"))


def test_seed_elongation_limit_needs_legacy():
    with pytest.raises(ProfileError, match="detector.elongation_max = 2.0 is invalid: OpenMV "
                                           "elongation is in \\[0, 1\\]"):
        make_profile(elongation_max=2.0)
