"""The camera boards balloon knows, by the name a profile's ``camera.board`` gives.

A board says which of the host's LAB conversions matches its firmware (imlib's ``nicla``
float path or the ``lut`` table of other OpenMV Cams), its image sensor, and the UART buses
on its header (``[output.uart] bus``). Adding a board is adding an entry here.

Example:
    >>> get_board("nicla-vision").lab
    'nicla'
"""

from __future__ import annotations

from dataclasses import dataclass

from balloon_cli.errors import ProfileError


@dataclass(frozen=True)
class Board:
    """One camera board.

    Attributes:
        name: the profile's ``camera.board`` value.
        title: what people call it.
        lab: the LAB conversion its firmware uses (:mod:`balloon_cli.imlib.lab` board).
        sensor: its image sensor.
        uart_buses: the UARTs on its header, for the robot link.
    """

    name: str
    title: str
    lab: str
    sensor: str
    uart_buses: tuple[int, ...]


#: name -> Board. The Nicla Vision's only header UART is UART4 (``pyb.UART(4, baud)``).
BOARDS: dict[str, Board] = {
    b.name: b for b in (
        Board("nicla-vision", "Arduino Nicla Vision", lab="nicla", sensor="GC2145",
              uart_buses=(4,)),
    )
}


def get_board(name: str) -> Board:
    """The board called `name`.

    Raises:
        ProfileError: an unknown name, naming the known ones.
    """
    try:
        return BOARDS[name]
    except (KeyError, TypeError):
        raise ProfileError(f"camera.board = {name!r} is invalid: must be one of "
                           + ", ".join(BOARDS)) from None
