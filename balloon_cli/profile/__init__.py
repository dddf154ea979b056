"""Profiles: one TOML file holding everything the camera and `balloon eval` need.

A profile has the sections ``[profile]``, ``[colour]`` (absent until `balloon fit`
has run), ``[camera]`` (with ``[camera.gains]`` once `balloon gains` has run),
``[detector]`` and ``[tracker]``. Every default is the seed algorithm's number
(see the README). Objects are frozen dataclasses validated when they are
built; :func:`load` and :func:`dump` round-trip exactly (``load(dump(p)) == p``).

* :mod:`.checks`: the validation helpers the sections share.
* :mod:`.colour`: ``[colour]``: the colour models and the targets that name them.
* :mod:`.sections`: ``[profile]``, ``[camera]``, ``[detector]``, ``[tracker]``, ``[output]``.
* :mod:`.model`: :class:`Profile`, the whole profile.
* :mod:`.toml`: the TOML mapping: :func:`load`, :func:`dump` and friends.
* :mod:`.paths`: names and paths (``--profile NAME``).

Everything public is imported here: use ``from balloon_cli import profile as profiles``.

Example:
    >>> p = Profile.new("green")
    >>> p.detector.sensitivity
    2.7
"""

from __future__ import annotations

from balloon_cli.errors import ProfileError
from balloon_cli.profile.checks import Matrix2
from balloon_cli.profile.colour import (COLOUR_MODELS, MAX_BACKGROUND_COMPONENTS,
                                        MAX_COMPONENTS, MAX_TOTAL_COMPONENTS, Background,
                                        Colour, Component, Source, Target, inverse2)
from balloon_cli.profile.model import MAX_TARGETS, Profile
from balloon_cli.profile.paths import load_named, profiles_dir, resolve
from balloon_cli.profile.sections import (BOARDS, FRAMESIZES, LEGACY_ELONGATION_MAX, MAX_NAME,
                                          SCHEMA_VERSION, UART_BAUDS, UART_BUSES, UART_FORMATS,
                                          Camera, Detector, Gains, Output, ProfileInfo, Tracker,
                                          Uart)
from balloon_cli.profile.toml import (dump, dumps, from_dict, load, loads,
                                      replace_section_text, to_dict)

__all__ = [
    "BOARDS", "COLOUR_MODELS", "FRAMESIZES", "LEGACY_ELONGATION_MAX", "MAX_BACKGROUND_COMPONENTS",
    "MAX_COMPONENTS", "MAX_NAME", "MAX_TARGETS", "MAX_TOTAL_COMPONENTS", "SCHEMA_VERSION",
    "UART_BAUDS", "UART_BUSES", "UART_FORMATS",
    "Matrix2", "inverse2", "ProfileError",
    "ProfileInfo", "Source", "Component", "Background", "Colour", "Target", "Gains", "Camera",
    "Detector", "Tracker", "Uart", "Output", "Profile",
    "from_dict", "to_dict", "dumps", "loads", "load", "dump", "replace_section_text",
    "profiles_dir", "resolve", "load_named",
]
