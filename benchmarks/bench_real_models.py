"""Colour models compared on held-out real Nicla frames (still-frame hits / false locks / misses).

Frames: ../shared/data/nicla_frames with the labels tests/data/nicla_boxes.csv (37 frames),
split by ``balloon_cli.truth.boxes.split_names`` with holdout_every = 3: 25 tuning frames,
12 held-out frames (every 3rd labelled frame). Rule (``balloon_cli.scoring.stills``): reset,
feed the still 3 times, take the blob chosen on the last step; hit = its centre inside a green
box, false lock = a blob chosen whose centre is inside none, miss = no blob chosen on a frame
with a green balloon (a frame can be none of the three: a correct rejection of the ``none``
frame).

Rows:

- original: the seed's algorithm (legacy = true, elongation_max 2.0), gaussian fitted from
  samples/green_center.txt (as tests/test_real_improvement.py);
- default: profiles/green.toml (the same gaussian, quirks fixed);
- mixture from green_center.txt: K by BIC, and K = 2, 3 where BIC chose otherwise;
- gaussian + background and mixture + background, fitted from the tuning frames' cells
  (``fit_files(frames=, boxes=, holdout_every=3)``; positives = cells inside green boxes,
  background = cells touching none; 1 background component, weight 1);
- tuned: profiles/green-tuned.toml (what ``balloon tune`` found on the tuning frames).

Rows fitted here use the fixed detector defaults (``Profile.new``). "ops x" is the worst-case
per-cell operation count over the gaussian's (``colour.mixture.op_counts``). Tuning-frame
numbers of the frame-fitted and tuned rows are in-sample. Skipped (returns True) without
../shared/data.

Run: ``.venv/bin/python benchmarks/bench_real_models.py`` (or ``python -m benchmarks real``).
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script
    sys.path.insert(0, str(ROOT))

from balloon_cli import profile as P  # noqa: E402
from balloon_cli.colour import gaussian, samples  # noqa: E402
from balloon_cli.colour.fit import fit_files  # noqa: E402
from balloon_cli.colour.mixture import op_counts  # noqa: E402
from balloon_cli.pipeline import params_from_profile  # noqa: E402
from balloon_cli.scoring.stills import StillScore, score_stills  # noqa: E402
from balloon_cli.truth.boxes import (LabelledFrame, load_boxes, load_frames,  # noqa: E402
                                     split_names)

SHARED = ROOT.parent / "shared" / "data"
FRAMES = SHARED / "nicla_frames"
GREEN = SHARED / "samples" / "green_center.txt"
BOXES = ROOT / "tests" / "data" / "nicla_boxes.csv"
PROFILES = ROOT / "profiles"
HOLDOUT_EVERY = 3
TARGET_RATIO = 2.0


@dataclass(frozen=True)
class Row:
    name: str
    held: StillScore
    train: StillScore
    ops_ratio: float
    fail_ops: int
    pass_ops: int


def seed_colour() -> P.Colour:
    """The seed's gaussian of green_center.txt (epsilon 0.2)."""
    ab = samples.read_samples(GREEN).ab
    fit = gaussian.fit_gaussian(ab, 0.2)
    return P.Colour(mean=tuple(fit.mean), covariance=tuple(map(tuple, fit.covariance)),
                    epsilon=0.2, n_samples=fit.n_samples)


def build_models(tmp: Path) -> list[tuple[str, P.Profile]]:
    """(row name, profile) for every row of the table; fitted profiles are written in `tmp`."""
    out: list[tuple[str, P.Profile]] = [
        ("original (legacy gaussian)", P.Profile.new("green", legacy=True)
         .with_colour(seed_colour())),
        ("default green.toml", P.load(PROFILES / "green.toml")),
    ]

    def fit(tag: str, **kw) -> tuple[P.Profile, int]:
        rep = fit_files(kw.pop("paths", []), output=str(tmp / f"{tag}.toml"), name="green",
                        **kw)
        col = rep.profile.require_colour()
        return rep.profile, (len(col.components) if col.model == "mixture" else 1)

    prof, k_bic = fit("mix", paths=[GREEN], model="mixture")
    out.append((f"mixture K={k_bic} (BIC), green_center", prof))
    for k in (2, 3):
        if k != k_bic:
            out.append((f"mixture K={k}, green_center",
                        fit(f"mix{k}", paths=[GREEN], model="mixture", components=k)[0]))
    frames = {"frames": FRAMES, "boxes": BOXES, "holdout_every": HOLDOUT_EVERY}
    out.append(("gaussian + bg, tuning frames", fit("gbg", model="gaussian", **frames)[0]))
    prof, k_bic = fit("mbg", model="mixture", **frames)
    out.append((f"mixture K={k_bic} (BIC) + bg, tuning frames", prof))
    if k_bic != 2:
        out.append(("mixture K=2 + bg, tuning frames",
                    fit("mbg2", model="mixture", components=2, **frames)[0]))
    out.append(("tuned green-tuned.toml", P.load(PROFILES / "green-tuned.toml")))
    return out


def split_frames() -> tuple[list[LabelledFrame], list[LabelledFrame]]:
    """(tuning frames, held-out frames) of the labelled real frames."""
    table = load_boxes(BOXES)
    train_n, held_n = split_names(table.names(), HOLDOUT_EVERY)
    frames = load_frames(FRAMES, table)
    return ([f for f in frames if f.name in set(train_n)],
            [f for f in frames if f.name in set(held_n)])


def compute() -> list[Row]:
    train, held = split_frames()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        models = build_models(Path(tmp))
    for name, prof in models:
        counts = op_counts(params_from_profile(prof))
        rows.append(Row(name, score_stills(held, prof),
                        score_stills(train, prof), counts.worst_ratio, counts.fail,
                        counts.pass_max))
    return rows


def markdown(rows: list[Row]) -> str:
    n_h, n_t = rows[0].held.frames, rows[0].train.frames
    lines = [f"| model | held-out hits / {n_h} | held-out false locks | held-out misses | "
             f"held-out AUC | tuning hits / {n_t} | tuning false locks | ops x (fail/pass) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r.name} | {r.held.hits} | {r.held.false_locks} | {r.held.misses} | "
                     f"{r.held.auc:.3f} | {r.train.hits} | {r.train.false_locks} | "
                     f"{r.ops_ratio:.2f} ({r.fail_ops}/{r.pass_ops}) |")
    return "\n".join(lines)


def main() -> bool:
    if not (FRAMES.is_dir() and GREEN.is_file()):
        print(f"   skipped: {SHARED} (real Nicla frames and samples) is not beside this "
              f"checkout")
        return True
    start = time.perf_counter()
    rows = compute()
    print(markdown(rows))
    ok = all(r.ops_ratio <= TARGET_RATIO for r in rows)
    print(f"   held-out: {rows[0].held.frames} frames (every {HOLDOUT_EVERY}rd labelled frame); "
          f"tuning: {rows[0].train.frames}; {time.perf_counter() - start:.1f} s")
    print(f"   target: every model's worst case <= {TARGET_RATIO}x the gaussian's per-cell "
          f"operations: {'met' if ok else 'MISSED'}")
    return ok


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
