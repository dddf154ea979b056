"""The board registry: what a profile's camera.board selects."""

from __future__ import annotations

import dataclasses

import pytest

from balloon_cli import boards
from balloon_cli import profile as P
from balloon_cli.pipeline import Detector


def test_the_nicla_vision_entry():
    b = boards.get_board("nicla-vision")
    assert (b.lab, b.sensor, b.uart_buses) == ("nicla", "GC2145", (4,))
    assert P.BOARDS == tuple(boards.BOARDS) and P.Camera().board_info is b


def test_an_unknown_board_names_the_known_ones():
    with pytest.raises(P.ProfileError, match="camera.board = 'pixy2' is invalid: must be one "
                                             "of nicla-vision"):
        boards.get_board("pixy2")
    with pytest.raises(P.ProfileError, match="camera.board"):
        P.Camera(board="pixy2")


def test_the_detector_takes_its_lab_conversion_from_the_board():
    p = P.load_named("green-samples")
    assert Detector(p)._board == "nicla"
    assert Detector(p, board="lut")._board == "lut"   # an explicit variant still wins


def test_the_uart_bus_is_checked_against_the_profiles_board(monkeypatch):
    wide = dataclasses.replace(boards.BOARDS["nicla-vision"], uart_buses=(1, 4))
    monkeypatch.setitem(boards.BOARDS, "nicla-vision", wide)
    p = P.load_named("balloons")
    assert p.output.uart.bus == 4
    narrow = dataclasses.replace(wide, uart_buses=(1,))
    monkeypatch.setitem(boards.BOARDS, "nicla-vision", narrow)
    with pytest.raises(P.ProfileError, match="output.uart.bus = 4 is invalid: the Arduino "
                                             "Nicla Vision has UART 1"):
        P.load_named("balloons")
