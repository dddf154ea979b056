"""Fixtures of the firmware tests: clips made here, emulators powered off after each test."""

from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli.device.emulator import shutdown_all

from .clips import write_mp4, write_pngs

GOLDEN = Path(__file__).resolve().parent / "golden"


@pytest.fixture(autouse=True)
def _power_off_emulators():
    yield
    shutdown_all()


@pytest.fixture
def update_golden(request) -> bool:
    """True with ``pytest --update-golden`` (the option lives in tests/conftest.py)."""
    return bool(request.config.getoption("--update-golden", default=False))


@pytest.fixture(scope="session")
def disc_mp4(tmp_path_factory) -> Path:
    """70 frames, 320x240 (resized to the profile's 240x160), a green disc on grey."""
    return write_mp4(tmp_path_factory.mktemp("clips") / "disc.mp4", 70)


@pytest.fixture(scope="session")
def busy_pngs(tmp_path_factory) -> Path:
    """A directory of 60 PNG frames at 240x160: the disc plus distractors and an occluder."""
    return write_pngs(tmp_path_factory.mktemp("clips") / "busy", 60, distractors=True)


@pytest.fixture(scope="session")
def glint_pngs(tmp_path_factory) -> Path:
    """The busy clip with highlight dots: on the big disc in two frames of three, on the
    small disc always (see clips.disc_frame)."""
    return write_pngs(tmp_path_factory.mktemp("clips") / "glint", 60, distractors=True,
                      glint=True)


@pytest.fixture(scope="session")
def two_colour_pngs(tmp_path_factory) -> Path:
    """60 PNG frames at 240x160: a green and a purple disc crossing (clips.two_colour_frame)."""
    from .clips import write_two_colour_pngs

    return write_two_colour_pngs(tmp_path_factory.mktemp("clips") / "two", 60)
