"""Benchmark `balloon eval`: decode-only fps vs eval fps on a synthetic 320x240 clip, and
peak RSS for a short and a 10x longer clip (each in its own subprocess).

Targets (eval frames/s over decode-only frames/s, medians of alternated whole runs), each
printed as met / MISSED / skipped:

- the still clip (the best case: a still camera's cells repeat): >= STILL_TARGET;
- the same clip with new noise in every frame (a moving camera): >= MOVING_TARGET;
- the real Nicla frames looped (resized to HQVGA): >= REAL_TARGET (skipped without
  ../shared/data);
- memory stays flat: peak RSS for 10x the frames grows by <= RSS_GROWTH_MIB.

Run: .venv/bin/python benchmarks/bench_eval.py [--frames N]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script (and as the --child subprocess)
    sys.path.insert(0, str(ROOT))

from benchmarks import MET, MISSED, verdict  # noqa: E402

SIZE_WH = (320, 240)
# What the code meets on the idle 2-core machine, measured five times each: still 0.67-0.83
# (README's claim: >= 0.6), moving 0.84-1.13, real 0.74-0.86 (0.38-0.50 before the compiled
# INTER_AREA shrink and box_l_max, now box_l_stats), RSS growth +0.0 MiB. Another
# process on the machine takes eval's second core and the ratios drop (0.44, 0.18): the
# runner prints when that happened (benchmarks/__main__.py).
STILL_TARGET = 0.6
MOVING_TARGET = 0.7
REAL_TARGET = 0.6
RSS_GROWTH_MIB = 4.0


def make_clip(path: Path, frames: int, moving: bool = False) -> Path:
    """A green disc bouncing on a grey, slightly noisy background (mp4v).

    `moving`: new noise in every frame, as from a moving camera, so that no cell's pixels
    repeat from one frame to the next (the means cannot be reused).
    """
    import cv2
    import numpy as np

    rng = np.random.default_rng(0)
    noise = rng.integers(-6, 7, (SIZE_WH[1], SIZE_WH[0], 3))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, SIZE_WH)
    for i in range(frames):
        if moving:
            noise = rng.integers(-6, 7, (SIZE_WH[1], SIZE_WH[0], 3))
        f = np.clip(128 + noise, 0, 255).astype(np.uint8)
        x = 60 + (i * 4) % 200
        y = 120 + int(40 * np.sin(i / 9))
        cv2.circle(f, (x, y), 28, (40, 190, 40), -1)
        writer.write(f)
    writer.release()
    return path


def profile_for_clip():
    import numpy as np

    from balloon_cli import profile as profiles
    from balloon_cli.imlib.lab import bgr888_to_rgb565, rgb565_to_lab

    lab = rgb565_to_lab(bgr888_to_rgb565(np.array([[[40, 190, 40]]], np.uint8)))[0, 0]
    c = profiles.Colour(mean=(float(lab[1]), float(lab[2])), covariance=((9.0, 0.0), (0.0, 9.0)))
    p = profiles.Profile.new("bench").with_colour(c)
    import dataclasses

    return dataclasses.replace(p, camera=dataclasses.replace(p.camera, framesize="QVGA"))


REAL_FRAMES = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "nicla_frames"


def make_real_clip(path: Path, loops: int = 3) -> Path | None:
    """The real Nicla frames of ../shared/data (320x240), looped, as mp4v; None without them."""
    import cv2

    files = sorted(REAL_FRAMES.glob("*.jpg")) if REAL_FRAMES.is_dir() else []
    if not files:
        return None
    frames = [cv2.imread(str(f)) for f in files]
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (w, h))
    for _ in range(loops):
        for f in frames:
            writer.write(f)
    writer.release()
    return path


def decode_fps(path: Path, loop_only: list[float] | None = None) -> float:
    """Frames per second of an OpenCV read loop, opening the file included (appends the
    loop's own rate, after opening, to `loop_only` when given)."""
    import cv2

    t0 = time.perf_counter()
    cap = cv2.VideoCapture(str(path))
    n, t1 = 0, time.perf_counter()
    while cap.read()[0]:
        n += 1
    t2 = time.perf_counter()
    cap.release()
    if loop_only is not None:
        loop_only.append(n / (t2 - t1))
    return n / (t2 - t0)


def eval_fps(path: Path, profile=None, loop_only: list[float] | None = None
             ) -> tuple[float, int]:
    """(frames per second of a whole `evaluate` call, frames tracking); appends the frame
    loop's own rate (``EvalReport.fps``: after opening and set-up) to `loop_only`."""
    from balloon_cli.scoring.eval import evaluate

    profile = profile if profile is not None else profile_for_clip()
    t0 = time.perf_counter()
    report = evaluate(path, profile)
    if loop_only is not None:
        loop_only.append(report.fps)
    return report.frames / (time.perf_counter() - t0), report.frames_tracking


def alternated(path: Path, rounds: int, profile=None, loops: dict | None = None
               ) -> tuple[list[float], list[float], int]:
    """(decode fps, eval fps of each run, frames tracking): one warm-up eval, then
    `rounds` decode/eval pairs alternated, so that machine load hits both alike. With
    `loops`, its "decode" and "eval" lists get the loop-only rates."""
    eval_fps(path, profile)  # warm up: LAB table, imports
    decs, evs, tracking = [], [], 0
    for _ in range(max(1, rounds)):
        decs.append(decode_fps(path, loops["decode"] if loops is not None else None))
        ev, tracking = eval_fps(path, profile, loops["eval"] if loops is not None else None)
        evs.append(ev)
    return decs, evs, tracking


def _child(path: str) -> None:
    from balloon_cli.scoring.eval import evaluate

    report = evaluate(path, profile_for_clip())
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    print(json.dumps({"frames": report.frames, "maxrss_mib": rss_kib / 1024}))


def peak_rss(path: Path) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", str(path)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames in the short clip")
    ap.add_argument("--rounds", type=int, default=7,
                    help="decode and eval runs, alternated; the medians are compared")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args([] if argv is None and __name__ != "__main__" else argv)
    if args.child:
        _child(args.child)
        return MET
    checks: dict[str, bool | None] = {}
    with tempfile.TemporaryDirectory() as tmp:
        short = make_clip(Path(tmp) / "short.mp4", args.frames)
        long = make_clip(Path(tmp) / "long.mp4", args.frames * 10)
        loops: dict[str, list[float]] = {"decode": [], "eval": []}
        decs, evs, tracking = alternated(short, args.rounds, loops=loops)
        dec, ev = statistics.median(decs), statistics.median(evs)
        from balloon_cli._native import status

        kernels = status()
        compiled = sum(v == "native" for v in kernels.values())
        print(f"clip: {SIZE_WH[0]}x{SIZE_WH[1]} mp4v, {args.frames} frames "
              f"(tracking in {tracking}); compiled kernels {compiled}/{len(kernels)}")
        print(f"decode only : {dec:8.1f} frames/s  (median of {len(decs)}; "
              f"{min(decs):.0f}..{max(decs):.0f})")
        print(f"balloon eval: {ev:8.1f} frames/s  (median of {len(evs)}; "
              f"{min(evs):.0f}..{max(evs):.0f})")
        ratio = ev / dec
        checks["still"] = ratio >= STILL_TARGET
        print(f"ratio       : {ratio:8.3f}  (target >= {STILL_TARGET}; whole runs, opening "
              f"included): {verdict(checks['still'])}")
        ldec, lev = statistics.median(loops["decode"]), statistics.median(loops["eval"])
        print(f"frame loops only (after opening and set-up): decode {ldec:.0f}, eval "
              f"{lev:.0f} frames/s, ratio {lev / ldec:.3f}")
        moving = make_clip(Path(tmp) / "moving.mp4", args.frames, moving=True)
        mdecs, mevs, _ = alternated(moving, args.rounds // 2)
        mdec, mev = statistics.median(mdecs), statistics.median(mevs)
        checks["moving"] = mev / mdec >= MOVING_TARGET
        print(f"moving-camera clip (no pixel repeats): decode {mdec:.0f}, eval {mev:.0f} "
              f"frames/s, ratio {mev / mdec:.3f} (target >= {MOVING_TARGET}): "
              f"{verdict(checks['moving'])}")
        real = make_real_clip(Path(tmp) / "real.mp4")
        if real is None:
            checks["real"] = None
            print(f"real Nicla frames: {verdict(None)} ({REAL_FRAMES} is not beside this "
                  f"checkout)")
        else:
            from balloon_cli import profile as profiles

            green = profiles.load(Path(__file__).resolve().parents[1] / "profiles" / "green.toml")
            rdecs, revs, _ = alternated(real, args.rounds // 2, green)
            rdec, rev = statistics.median(rdecs), statistics.median(revs)
            checks["real"] = rev / rdec >= REAL_TARGET
            print(f"real Nicla frames (../shared/data, 320x240 -> HQVGA green.toml): decode "
                  f"{rdec:.0f}, eval {rev:.0f} frames/s, ratio {rev / rdec:.3f} (target >= "
                  f"{REAL_TARGET}): {verdict(checks['real'])}")
        a, b = peak_rss(short), peak_rss(long)
        growth = b["maxrss_mib"] - a["maxrss_mib"]
        checks["memory"] = growth <= RSS_GROWTH_MIB
        print(f"peak RSS    : {a['maxrss_mib']:.1f} MiB for {a['frames']} frames, "
              f"{b['maxrss_mib']:.1f} MiB for {b['frames']} frames "
              f"(growth {growth:+.1f} MiB; target <= {RSS_GROWTH_MIB:g}): "
              f"{verdict(checks['memory'])}")
    return MISSED if False in checks.values() else MET


if __name__ == "__main__":
    sys.exit(1 if main() is MISSED else 0)
