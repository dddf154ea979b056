"""Ideas for a detector that generalises, scored by leaving one scene out on real frames.

Frames: ../shared/data/nicla_frames, every balloon labelled in tests/data/nicla_boxes.csv
(92 frames, three scenes found by frame-number gaps: 0001-0035, 0071-0088, 0121-0165).
For each row and each scene, the profile is made from the *other two* scenes' frames and
scored on the scene left out (``scoring.scenes.leave_one_scene_out``); rows marked "fixed"
are one profile made from none of these frames (the seed's samples), scored on every scene.
Rule (``scoring.stills``): reset, feed the still 3 times, take the blob chosen on the last
step; hit = its centre inside a box of the target colour, false lock = inside none, miss =
nothing chosen on a frame with a target.

Cost on the camera, per frame, against the seed:
- ``ops x``: worst-case per-cell arithmetic of the colour decision over the seed's gaussian
  (``colour.mixture.op_counts``: +, -, *, / and compares per grid cell);
- ``stats x``: pixels read by ``get_statistics`` per frame over the seed's (the 12x18 grid
  covers the frame, 38,400 pixels at HQVGA; the highlight stage adds the boxes of the
  candidates it looks at, counted here over every step of every frame).
The other per-frame work (mask, morphology, find_blobs, Kalman) is the seed's, so the frame
costs at most the larger of the two ratios. Target: <= 1.5x.

Run: ``.venv/bin/python benchmarks/bench_real_models.py [green|purple]`` (or ``python -m
benchmarks real``). Skipped (returns SKIPPED, not a pass) without ../shared/data.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script
    sys.path.insert(0, str(ROOT))

from balloon_cli import profile as P  # noqa: E402
from benchmarks import MET, MISSED, SKIPPED  # noqa: E402
from balloon_cli.colour.fit import profile_from_frames  # noqa: E402
from balloon_cli.colour.mixture import op_counts  # noqa: E402
from balloon_cli.pipeline import detector as detector_module  # noqa: E402
from balloon_cli.pipeline import params_from_profile  # noqa: E402
from balloon_cli.scoring import recipe  # noqa: E402
from balloon_cli.scoring.eval import legacy_profile  # noqa: E402
from balloon_cli.scoring.scenes import SceneReport, fixed, group, leave_one_scene_out  # noqa: E402
from balloon_cli.truth.boxes import load_boxes, load_frames, scenes  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"
FRAMES = SHARED / "nicla_frames"
BOXES = ROOT / "tests" / "data" / "nicla_boxes.csv"
PROFILES = ROOT / "profiles"
TARGET_RATIO = 1.5
GRID_PIXELS = 240 * 160


@dataclass(frozen=True)
class Row:
    report: SceneReport
    kind: str          # "fixed" or "LOSO"
    ops_ratio: float
    stats_ratio: float


def _with(p: P.Profile, **detector) -> P.Profile:
    return dataclasses.replace(p, detector=dataclasses.replace(p.detector, **detector))


def _fitted(label: str, *, bg: float, highlight: int, model: str = "gaussian",
            ceiling: bool = False) -> Callable:
    base = _with(P.Profile.new(label), highlight_min=highlight)

    def make(frames):
        prof = profile_from_frames(base, frames, label=label, background_weight=max(bg, 1.0),
                                   l_ceiling=ceiling)
        if bg == 0:
            prof = prof.with_colour(dataclasses.replace(prof.colour, background=None))
        if model == "mixture":
            from balloon_cli.colour.fit import fit_colour
            from balloon_cli.colour.frames import cell_samples

            cells = cell_samples(frames, base, label=label)
            colour = fit_colour(cells.positive, model="mixture", components=2,
                                background=cells.background, background_weight=bg).colour
            prof = base.with_colour(dataclasses.replace(
                colour, l_mean_max=prof.require_colour().l_mean_max))
        return prof
    return make


def rows_for(label: str, by_scene) -> list[tuple[str, str, object]]:
    """(name, kind, profile or recipe) of every idea measured for `label`."""
    out: list[tuple[str, str, object]] = []
    if label == "green":
        seed = P.load(PROFILES / "green-samples.toml")
        out += [("the seed (legacy, fit of green_center.txt)", "fixed", legacy_profile(seed)),
                ("green-samples.toml (the same fit, quirks fixed)", "fixed", seed),
                ("  + highlight stage 85", "fixed", _with(seed, highlight_min=85))]
    out += [
        ("fit from labelled frames, no background", "LOSO", _fitted(label, bg=0, highlight=0)),
        ("  + background weight 1 (fit's default)", "LOSO", _fitted(label, bg=1, highlight=0)),
        ("  + background weight 2.5", "LOSO", _fitted(label, bg=2.5, highlight=0)),
        ("  + highlight stage 85", "LOSO", _fitted(label, bg=2.5, highlight=85)),
        ("  + L ceiling from the boxes = the recipe (shipped)", "LOSO",
         lambda frames: recipe.make(frames, label)),
        ("  recipe, highlight 90", "LOSO", _fitted(label, bg=2.5, highlight=90, ceiling=True)),
        ("  recipe, background weight 4", "LOSO",
         _fitted(label, bg=4, highlight=85, ceiling=True)),
        ("  recipe with a 2-component mixture", "LOSO",
         _fitted(label, bg=2.5, highlight=85, model="mixture", ceiling=True)),
    ]
    return out


class _Counter:
    """Counts the pixels the highlight stage reads (wraps the detector's box_l_stats)."""

    def __init__(self) -> None:
        self.pixels = 0
        self._real = detector_module.box_l_stats

    def __enter__(self):
        def counted(frame, box, board="nicla", **kw):
            self.pixels += int(box[2]) * int(box[3])
            return self._real(frame, box, board, **kw)
        detector_module.box_l_stats = counted
        return self

    def __exit__(self, *exc) -> None:
        detector_module.box_l_stats = self._real


def measure(label: str) -> list[Row]:
    table = load_boxes(BOXES)
    frames = load_frames(FRAMES, table)
    by_scene = group(frames, {k: s for s, ks in scenes(table).items() for k in ks})
    steps = 3 * len(frames)
    rows = []
    for name, kind, what in rows_for(label, by_scene):
        with _Counter() as counter:
            if kind == "fixed":
                report = fixed(by_scene, what, name=name, label=label)
                prof = what
            else:
                report = leave_one_scene_out(by_scene, what, name=name, label=label)
                prof = what(frames)
        ops = op_counts(params_from_profile(prof)).worst_ratio
        rows.append(Row(report, kind, ops, (GRID_PIXELS * steps + counter.pixels)
                        / (GRID_PIXELS * steps)))
    return rows


def markdown(rows: list[Row]) -> str:
    names = [s.scene for s in rows[0].report.scenes]
    head = " | ".join(f"{n} (of {rows[0].report.scene(n).targets})" for n in names)
    lines = [f"| idea | how | {head} | all scenes | hit rate | ops x | stats x |",
             "|---|---|" + "---:|" * (len(names) + 4)]
    for r in rows:
        cells = " | ".join(f"{s.held.hits} / {s.held.false_locks} / {s.held.misses}"
                           for s in r.report.scenes)
        rep = r.report
        lines.append(f"| {rep.name} | {r.kind} | {cells} | {rep.hits} / {rep.false_locks} / "
                     f"{rep.misses} | {rep.hit_rate:.1%} | {r.ops_ratio:.2f} | "
                     f"{r.stats_ratio:.3f} |")
    return "\n".join(lines)


def main(labels: tuple[str, ...] = ("green", "purple")):
    if not FRAMES.is_dir():
        print(f"   skipped: {SHARED} (real Nicla frames) is not beside this checkout: no "
              f"target checked")
        return SKIPPED
    ok = True
    for label in labels:
        start = time.perf_counter()
        rows = measure(label)
        print(f"   {label}: hits / false locks / misses of the scene left out")
        print(markdown(rows))
        shipped = next(r for r in rows if "shipped" in r.report.name)
        cost = max(shipped.ops_ratio, shipped.stats_ratio)
        ok &= cost <= TARGET_RATIO
        print(f"   shipped {label}: camera cost <= {cost:.2f}x the seed's per frame (target "
              f"<= {TARGET_RATIO}x: {'met' if cost <= TARGET_RATIO else 'MISSED'}); "
              f"{time.perf_counter() - start:.1f} s\n")
    return MET if ok else MISSED


if __name__ == "__main__":
    sys.exit(1 if main(tuple(sys.argv[1:]) or ("green", "purple")) is MISSED else 0)
