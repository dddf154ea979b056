"""Shared fixtures of the pipeline tests: small profiles and their parameter dicts."""

from __future__ import annotations

import dataclasses

import pytest

from balloon_cli import profile as profiles
from balloon_cli.pipeline import params_from_profile

#: The Nicla's green: a, b of a saturated green in the board's LAB is about (-60, 50).
GREEN = profiles.Colour(mean=(-40.0, 35.0), covariance=((30.0, 0.0), (0.0, 30.0)))


def make_profile(*, legacy: bool = False, framesize: str = "HQVGA",
                 colour: profiles.Colour = GREEN, **detector) -> profiles.Profile:
    p = profiles.Profile.new("test", legacy=legacy).with_colour(colour)
    p = dataclasses.replace(p, camera=dataclasses.replace(p.camera, framesize=framesize))
    if detector:
        p = dataclasses.replace(p, detector=dataclasses.replace(p.detector, **detector))
    return p


@pytest.fixture
def fixed_params():
    return params_from_profile(make_profile())


@pytest.fixture
def legacy_params():
    return params_from_profile(make_profile(legacy=True))
