"""Fixtures for the device tests: every test gets fresh emulated cameras, powered off after."""

from __future__ import annotations

import time

import pytest

from balloon_cli.device import open_transport
from balloon_cli.device.emulator import shutdown_all


@pytest.fixture(autouse=True)
def _power_off_emulators():
    yield
    shutdown_all()


@pytest.fixture
def transport():
    t = open_transport("emu://nicla", timeout=5.0)
    yield t
    t.close()


def read_until(link, suffix: bytes, timeout: float = 5.0) -> bytes:
    """Read an emulator link until ``suffix`` (a safety-net timeout, not a timing assumption)."""
    data = b""
    deadline = time.monotonic() + timeout
    while not data.endswith(suffix):
        assert time.monotonic() < deadline, f"timed out waiting for {suffix!r}; got {data!r}"
        data += link.read(1, 0.1)
    return data
