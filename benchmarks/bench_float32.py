"""float32: how often the camera's single-precision decisions differ from eval's float64.

The Nicla's MicroPython rounds every float operation to float32; ``balloon eval`` computes
in float64. ``Detector(float32=True)`` (:mod:`balloon_cli.pipeline.float32`) decides as the
camera does. For every frame this counts where the two differ: the chosen blob, the lock
state, or the reported position rounded to 0.01 px. Frames: the 92 real ones (the shipped
green.toml, the seed, green-samples) and the synthetic scene suite (100 frames each,
green-samples and its legacy variant). Not a target: a report (README, "float32").
"""

from __future__ import annotations

import glob
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script
    sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402

from balloon_cli import profile as P  # noqa: E402
from benchmarks import REPORT  # noqa: E402
from balloon_cli.pipeline import Detector  # noqa: E402
from balloon_cli.scoring.eval import legacy_profile  # noqa: E402
from balloon_cli.synth import Renderer, get_scene  # noqa: E402

FRAMES = ROOT.parent / "shared" / "data" / "nicla_frames"
SYNTH = ("clean", "occlusion", "crossing", "white-wall", "fast", "arena")


def _key(r):
    blob = None if r.blob is None else (r.blob.x, r.blob.y, r.blob.w, r.blob.h)
    pos = None if r.track_x is None else (round(r.track_x, 2), round(r.track_y, 2))
    return blob, r.tracking, pos


def differences(profile, frames) -> dict[str, int]:
    a, b = Detector(profile), Detector(profile, float32=True)
    counts = {"frames": 0, "blob": 0, "lock": 0, "position": 0}
    for frame in frames:
        x, y = _key(a.step(frame)), _key(b.step(frame))
        counts["frames"] += 1
        counts["blob"] += x[0] != y[0]
        counts["lock"] += x[1] != y[1]
        counts["position"] += x[2] != y[2]
    return counts


def main():
    seed = P.load_named("green-samples")
    runs = []
    if FRAMES.is_dir():
        real = [cv2.imread(p) for p in sorted(glob.glob(str(FRAMES / "*.jpg")))]
        runs += [("real, green.toml", P.load_named("green"), real),
                 ("real, the seed (legacy)", legacy_profile(seed), real),
                 ("real, green-samples", seed, real)]
    for name in SYNTH:
        frames = [f for f, _ in Renderer(get_scene(name), frames=100)]
        runs += [(f"synth {name}, green-samples", seed, frames),
                 (f"synth {name}, legacy", legacy_profile(seed), frames)]
    total = {"frames": 0, "blob": 0, "lock": 0, "position": 0}
    print("| frames | profile | frames | chosen blob differs | lock differs | position differs |")
    print("|---|---|---:|---:|---:|---:|")
    for name, prof, frames in runs:
        c = differences(prof, frames)
        for k in total:
            total[k] += c[k]
        where, who = name.split(", ")
        print(f"| {where} | {who} | {c['frames']} | {c['blob']} | {c['lock']} | "
              f"{c['position']} |")
    print(f"   all: {total['frames']} frames; chosen blob differs in {total['blob']}, lock "
          f"state in {total['lock']}, position (0.01 px) in {total['position']}")
    if not FRAMES.is_dir():
        print(f"   real-frame rows: skipped ({FRAMES} is not beside this checkout)")
    return REPORT


if __name__ == "__main__":
    main()
