"""The recommended way to make a profile, and the shipped profiles it made.

The recipe (chosen by leaving one scene out on the 92 labelled real frames, see the README's
"Results on real Nicla Vision frames"): fit the colour model from the grid cells inside the
target's boxes on labelled frames of the venue, with a background model of every cell that
touches no target box at weight :data:`BACKGROUND_WEIGHT`, and turn on the highlight stage
at L >= :data:`HIGHLIGHT_MIN`. Every other detector and tracker setting is the seed's.
On the command line that is::

    cp profiles/green.toml profiles/myvenue.toml      # highlight_min = 85 comes with it
    balloon fit --frames FRAMES --boxes labels.csv --label green \\
        --background-weight 2.5 -o myvenue

``python -m balloon_cli.scoring.recipe --write`` remakes ``profiles/green.toml`` and
``profiles/purple.toml`` from ``../shared/data/nicla_frames`` and
``tests/data/nicla_boxes.csv`` (a maintainer's step; tests/scoring/test_recipe.py checks
that the shipped files are what it makes).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

from balloon_cli import profile as profiles
from balloon_cli.colour.fit import profile_from_frames
from balloon_cli.fsio import atomic_write_text
from balloon_cli.truth.boxes import LabelledFrame, load_boxes, load_frames

BACKGROUND_WEIGHT = 2.5
HIGHLIGHT_MIN = 85
REPO = Path(__file__).resolve().parents[2]
FRAMES = REPO.parent / "shared" / "data" / "nicla_frames"
BOXES = REPO / "tests" / "data" / "nicla_boxes.csv"
#: The shipped profiles: file name -> target label.
SHIPPED = {"green": "green", "purple": "purple"}


def base_profile(name: str) -> profiles.Profile:
    """A new profile with the recipe's detector settings (no colour model yet)."""
    p = profiles.Profile.new(name)
    return dataclasses.replace(p, detector=dataclasses.replace(p.detector,
                                                               highlight_min=HIGHLIGHT_MIN))


def make(frames: Sequence[LabelledFrame], label: str, name: str | None = None,
         sources: Sequence[profiles.Source] = ()) -> profiles.Profile:
    """The recipe's profile for `label` from labelled frames (no I/O)."""
    return profile_from_frames(base_profile(name or label), frames, label=label,
                               background_weight=BACKGROUND_WEIGHT, sources=sources)


def header(label: str) -> str:
    """The comment the shipped profile starts with: how it was made."""
    return (f"# The recommended {label} profile, made by `python -m balloon_cli.scoring.recipe "
            f"--write`:\n"
            f"# the colour model fitted from the cells of every '{label}' box of the 92 "
            f"labelled real Nicla frames\n"
            f"# (tests/data/nicla_boxes.csv; = balloon fit --frames ../shared/data/"
            f"nicla_frames --boxes tests/data/nicla_boxes.csv\n"
            f"# --label {label} --background-weight {BACKGROUND_WEIGHT:g}) and "
            f"detector.highlight_min = {HIGHLIGHT_MIN}. Scores: README, 'Results on real "
            f"Nicla Vision frames'.\n")


def render(label: str, name: str, frames: Sequence[LabelledFrame],
           sources: Sequence[profiles.Source] = ()) -> str:
    """The shipped file's text for `label`."""
    return header(label) + profiles.dumps(make(frames, label, name, sources))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m balloon_cli.scoring.recipe [--write]``: print or rewrite the profiles."""
    ap = argparse.ArgumentParser(prog="python -m balloon_cli.scoring.recipe",
                                 description="Remake the shipped profiles with the recipe.")
    ap.add_argument("--write", action="store_true", help="rewrite profiles/NAME.toml")
    args = ap.parse_args(argv)
    if not FRAMES.is_dir():
        print(f"no frames at {FRAMES}", file=sys.stderr)
        return 1
    table = load_boxes(BOXES)
    frames = load_frames(FRAMES, table)
    sources = [profiles.Source(file=BOXES.name, sha256=table.sha256)]
    for name, label in SHIPPED.items():
        text = render(label, name, frames, sources)
        path = REPO / "profiles" / f"{name}.toml"
        if args.write:
            atomic_write_text(path, text)
            print(f"wrote {path}")
        else:
            print(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
