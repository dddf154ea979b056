"""The recommended way to make a profile, and the shipped profiles it made.

The recipe (chosen by leaving one scene out on the 92 labelled real frames, see the README's
"Results on real Nicla Vision frames"): fit the colour model from the grid cells inside the
target's boxes on labelled frames of the venue, with a background model of every cell that
touches no target box at weight :data:`BACKGROUND_WEIGHT`; turn on the highlight stage at
L >= :data:`HIGHLIGHT_MIN`, and set the target's L ceiling from its boxes
(:func:`balloon_cli.colour.frames.l_mean_ceiling`). Every other detector and tracker setting
is the seed's. On the command line that is::

    cp profiles/green.toml profiles/myvenue.toml      # highlight_min = 85 comes with it
    balloon fit --frames FRAMES --boxes labels.csv --label green \\
        --background-weight 2.5 --l-ceiling -o myvenue

``python -m balloon_cli.scoring.recipe --write`` remakes ``profiles/green.toml``,
``profiles/purple.toml`` and ``profiles/balloons.toml`` (both targets, the UART packet on)
from ``../shared/data/nicla_frames`` and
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
#: The shipped profiles: file name -> the labels of its targets. ``balloons`` is the one for
#: the robot: both competition colours, green first, and the UART packet on.
SHIPPED = {"green": ("green",), "purple": ("purple",), "balloons": ("green", "purple")}


def base_profile(name: str) -> profiles.Profile:
    """A new profile with the recipe's detector settings (no colour model yet)."""
    p = profiles.Profile.new(name)
    return dataclasses.replace(p, detector=dataclasses.replace(p.detector,
                                                               highlight_min=HIGHLIGHT_MIN))


def make(frames: Sequence[LabelledFrame], label: str, name: str | None = None,
         sources: Sequence[profiles.Source] = ()) -> profiles.Profile:
    """The recipe's profile for `label` from labelled frames (no I/O)."""
    return profile_from_frames(base_profile(name or label), frames, label=label,
                               background_weight=BACKGROUND_WEIGHT, sources=sources,
                               l_ceiling=True)


def make_targets(frames: Sequence[LabelledFrame], labels: Sequence[str], name: str,
                 sources: Sequence[profiles.Source] = ()) -> profiles.Profile:
    """One profile holding the recipe's model of every label as a target (in that order),
    with the UART packet on beside USB: the robot selects the colour at run time."""
    p = base_profile(name)
    for label in labels:
        p = p.with_colour(make(frames, label, sources=sources).require_colour(), label)
    return dataclasses.replace(p, output=profiles.Output(usb=True, uart=profiles.Uart()))


def header(labels: Sequence[str]) -> str:
    """The comment the shipped profile starts with: how it was made."""
    label = labels[0] if len(labels) == 1 else "/".join(labels)
    fit = (f"# --label {label} --background-weight {BACKGROUND_WEIGHT:g} --l-ceiling)\n"
           if len(labels) == 1
           else f"# --label L --background-weight {BACKGROUND_WEIGHT:g} --l-ceiling --target L "
                f"for L in {', '.join(labels)}; [output.uart] on)\n")
    return (f"# The recommended {label} profile, made by `python -m balloon_cli.scoring.recipe "
            f"--write`:\n"
            f"# the colour model fitted from the cells of every '{label}' box of the 92 "
            f"labelled real Nicla frames\n"
            f"# (tests/data/nicla_boxes.csv; = balloon fit --frames ../shared/data/"
            f"nicla_frames --boxes tests/data/nicla_boxes.csv\n"
            + fit +
            f"# and detector.highlight_min = {HIGHLIGHT_MIN}. Scores: README, 'Results on real "
            f"Nicla Vision frames'.\n")


def render(name: str, frames: Sequence[LabelledFrame],
           sources: Sequence[profiles.Source] = ()) -> str:
    """The text of shipped profile `name` (see :data:`SHIPPED`)."""
    labels = SHIPPED[name]
    if len(labels) == 1:
        profile = make(frames, labels[0], name, sources)
    else:
        profile = make_targets(frames, labels, name, sources)
    return header(labels) + profiles.dumps(profile)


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
    for name in SHIPPED:
        text = render(name, frames, sources)
        path = REPO / "profiles" / f"{name}.toml"
        if args.write:
            atomic_write_text(path, text)
            print(f"wrote {path}")
        else:
            print(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
