"""The whole profile: its sections, its colour targets and the checks that span sections."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from balloon_cli.errors import ProfileError
from balloon_cli.profile.checks import fail
from balloon_cli.profile.colour import Colour, Target, default_target_name
from balloon_cli.profile.sections import (LEGACY_ELONGATION_MAX, Camera, Detector, Gains,
                                          Output, ProfileInfo, Tracker)

#: The most colour targets one profile holds (the packet's target id is one byte; main.py
#: keeps every target's parameters in memory and the robot switches between them).
MAX_TARGETS = 8


@dataclass(frozen=True)
class Profile:
    """A whole profile. Build one with :meth:`new`, :func:`load` or :func:`from_dict`.

    Attributes:
        targets: the colour targets (none until `balloon fit` has run); see :class:`Target`.
        active: the index of the target main.py starts with and `balloon eval` scores by
            default.
    """

    profile: ProfileInfo
    targets: tuple[Target, ...] = ()
    camera: Camera = field(default_factory=Camera)
    detector: Detector = field(default_factory=Detector)
    tracker: Tracker = field(default_factory=Tracker)
    output: Output = field(default_factory=Output)
    active: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "targets", tuple(self.targets))
        if len(self.targets) > MAX_TARGETS:
            fail("colour.targets", len(self.targets), f"at most {MAX_TARGETS} targets")
        names = [t.name for t in self.targets]
        if len(set(names)) != len(names):
            fail("colour.targets", names, "target names must be unique")
        if isinstance(self.active, bool) or not isinstance(self.active, int) or not (
                0 <= self.active < max(1, len(self.targets))):
            fail("colour.active", self.active, "must name one of the targets: "
                 + (", ".join(names) or "(none)"))
        uart = self.output.uart
        if uart is not None and uart.bus not in self.camera.board_info.uart_buses:
            fail("output.uart.bus", uart.bus, f"the {self.camera.board_info.title} has UART "
                 + " or ".join(map(str, self.camera.board_info.uart_buses)))
        w, h = self.camera.resolution_wh
        d = self.detector
        if d.elongation_max > 1 and not self.profile.legacy:
            fail("detector.elongation_max", d.elongation_max,
                 "OpenMV elongation is in [0, 1], so a limit above 1 rejects nothing; use a "
                 "value in [0, 1] (default 0.8), or legacy = true for the seed's 2.0")
        if d.grid_cols > w or d.grid_rows > h:
            fail("detector.grid_cols" if d.grid_cols > w else "detector.grid_rows",
                 d.grid_cols if d.grid_cols > w else d.grid_rows,
                 f"the {d.grid_rows}x{d.grid_cols} grid does not fit the "
                 f"{self.camera.framesize} frame ({w}x{h}): cells must be at least 1 pixel")

    @classmethod
    def new(cls, name: str, *, legacy: bool = False) -> Profile:
        """A profile with the seed's defaults and no colour model yet.

        With `legacy`, the detector also keeps the seed's ineffective elongation limit 2.0.
        """
        detector = Detector(elongation_max=LEGACY_ELONGATION_MAX) if legacy else Detector()
        return cls(profile=ProfileInfo(name=name, legacy=legacy), detector=detector)

    @property
    def name(self) -> str:
        return self.profile.name

    @property
    def colour(self) -> Colour | None:
        """The active target's colour model (None before `balloon fit`)."""
        return self.targets[self.active].colour if self.targets else None

    @property
    def target_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.targets)

    @property
    def active_name(self) -> str | None:
        return self.targets[self.active].name if self.targets else None

    def target_index(self, name: str | int | None) -> int:
        """The id of target `name` (None: the active one); a ProfileError names the choices."""
        if name is None:
            return self.active
        if isinstance(name, int) and not isinstance(name, bool) and 0 <= name < len(self.targets):
            return name
        for i, t in enumerate(self.targets):
            if t.name == name:
                return i
        raise ProfileError(f"profile {self.name!r} has no target {name!r}",
                           hint="its targets: " + (", ".join(self.target_names) or
                                                   "none yet (run balloon fit)"))

    def with_active(self, name: str | int) -> Profile:
        """The same profile starting with (and scoring) target `name`."""
        return dataclasses.replace(self, active=self.target_index(name))

    def renamed(self, name: str) -> Profile:
        """The same profile under another name (a lone target named after it follows)."""
        targets = self.targets
        if len(targets) == 1 and targets[0].name == default_target_name(self.name):
            targets = (Target(default_target_name(name), targets[0].colour),)
        return dataclasses.replace(self, profile=dataclasses.replace(self.profile, name=name),
                                   targets=targets)

    def with_colour(self, colour: Colour, target: str | None = None) -> Profile:
        """The same profile with one target's colour model replaced or added.

        Args:
            colour: the new model.
            target: the target's name; None replaces the active target (or, in a profile
                without targets, adds one named after the profile). A new name is appended.
        """
        targets = list(self.targets)
        if target is None:
            if targets:
                targets[self.active] = Target(targets[self.active].name, colour)
            else:
                targets.append(Target(default_target_name(self.name), colour))
            return dataclasses.replace(self, targets=tuple(targets))
        for i, t in enumerate(targets):
            if t.name == target:
                targets[i] = Target(target, colour)
                break
        else:
            targets.append(Target(target, colour))
        return dataclasses.replace(self, targets=tuple(targets))

    def with_gains(self, gains: Gains) -> Profile:
        """The same profile with ``[camera.gains]`` replaced."""
        return dataclasses.replace(self, camera=dataclasses.replace(self.camera, gains=gains))

    def require_colour(self, target: str | int | None = None) -> Colour:
        """The colour model of `target` (None: the active one), or a ProfileError telling
        the user to run `balloon fit`."""
        if not self.targets:
            raise ProfileError(f"profile {self.name!r} has no [colour] model",
                               hint=f"run: balloon fit SAMPLES.csv -o {self.name}")
        return self.targets[self.target_index(target)].colour
