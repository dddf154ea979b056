"""What `balloon tune` can search and how it splits: the names, ranges and choices, with no
numpy (the command line's help lists them before anything heavy is imported)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from balloon_cli import profile as profiles
from balloon_cli.errors import BalloonError

OBJECTIVES = ("hits-2fl", "auc")
SPLITS = ("scene", "interleaved")


class TuneError(BalloonError):
    """A bad search space, objective or source/truth pairing."""


@dataclass(frozen=True)
class Parameter:
    """A tunable parameter: where it lives, its default range and scale."""

    name: str
    lo: float
    hi: float
    integer: bool = False
    log: bool = False
    section: str = "detector"
    help: str = ""


#: What `--space NAME=LO:HI` may name, with the default ranges searched.
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("sensitivity", 1.0, 4.0, help="detector.sensitivity (threshold = 0.35 / it)"),
    Parameter("decay", 0.3, 0.95, help="detector.decay of failing cells"),
    Parameter("near_boost", 1.0, 3.0, help="detector.near_boost of blobs near the track"),
    Parameter("solidity_min", 0.0, 0.8, help="detector.solidity_min"),
    Parameter("aspect_min", 0.2, 0.8, help="detector.aspect_min"),
    Parameter("aspect_max", 1.5, 4.0, help="detector.aspect_max"),
    Parameter("elongation_max", 0.5, 1.0, help="detector.elongation_max"),
    Parameter("epsilon", 0.2, 20.0, log=True, section="colour",
              help="colour.epsilon (looseness added to every component)"),
    Parameter("components", 1, 2, integer=True, section="colour",
              help="mixture K (1 = the gaussian); refitted from the tuning frames"),
    Parameter("bg_weight", 0.0, 3.0, section="colour",
              help="colour.background.weight (0 = no background model)"),
    Parameter("highlight_min", 0, 100, integer=True,
              help="detector.highlight_min (0 = off): L the chosen blob's box must reach"),
)}
#: Searched when no --space is given.
DEFAULT_SPACE = ("sensitivity", "decay", "near_boost", "solidity_min", "aspect_min",
                 "aspect_max", "epsilon", "components", "bg_weight")


def parse_space(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["sensitivity=1.5:3", "components=1:3"]`` -> {name: (lo, hi)}; empty: the default.

    Raises:
        TuneError: an unknown name or a bad range, naming the allowed names.
    """
    if not items:
        return {n: (PARAMETERS[n].lo, PARAMETERS[n].hi) for n in DEFAULT_SPACE}
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, sep, rng = item.partition("=")
        name = name.strip()
        if name not in PARAMETERS:
            raise TuneError(f"--space {item!r}: unknown parameter {name!r}",
                            hint="known: " + ", ".join(PARAMETERS))
        lo_text, sep2, hi_text = rng.partition(":")
        try:
            lo, hi = float(lo_text), float(hi_text if sep2 else lo_text)
        except ValueError:
            raise TuneError(f"--space {item!r} is invalid: must be NAME=LO:HI, e.g. "
                            f"sensitivity=1.5:3") from None
        if not (sep and math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise TuneError(f"--space {item!r} is invalid: must be NAME=LO:HI with LO <= HI")
        if name == "components" and not (1 <= lo and hi <= profiles.MAX_COMPONENTS):
            raise TuneError(f"--space {item!r} is invalid: components must be in "
                            f"1..{profiles.MAX_COMPONENTS}")
        out[name] = (lo, hi)
    return out


__all__ = ["DEFAULT_SPACE", "OBJECTIVES", "PARAMETERS", "SPLITS", "Parameter", "TuneError",
           "parse_space"]
