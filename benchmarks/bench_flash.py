"""What `balloon flash` and `balloon sim` cost on the host (the tests assert behaviour only).

- render: ``render_main`` of the shipped ``green.toml`` (templates, the portable files
  inlined, the MicroPython syntax check with mpy-cross): the first call in a process, then
  the median of 5 more. Target: <= 2 s (the bound tests/firmware/test_mainpy.py asserted
  before wall-clock bounds moved here).
- sim: ``balloon sim --profile green`` on a 60-frame synthetic clip, emulated camera frames
  per wall-clock second (virtual time runs as fast as the host can). Target: > 5 frames/s
  (the bound tests/firmware/test_sim.py asserted).

Run: ``.venv/bin/python benchmarks/bench_flash.py`` (or ``python -m benchmarks flash``).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script
    sys.path.insert(0, str(ROOT))

from benchmarks import MET, MISSED, verdict  # noqa: E402

RENDER_TARGET_S = 2.0
SIM_TARGET_FPS = 5.0
SIM_FRAMES = 60


def main():
    from balloon_cli import profile as P
    from balloon_cli.firmware.mainpy import render_main
    from balloon_cli.firmware.sim import sim
    from balloon_cli.synth import get_scene, write_clip

    green = P.load_named("green")
    t0 = time.perf_counter()
    render_main(green)
    first = time.perf_counter() - t0
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        render_main(green)
        times.append(time.perf_counter() - t0)
    render_s = statistics.median(times)
    render_ok = render_s <= RENDER_TARGET_S
    print(f"   render main.py (green.toml, with the mpy-cross check): first {first:.3f} s, then "
          f"{render_s:.3f} s (median of 5; target <= {RENDER_TARGET_S:g} s): "
          f"{verdict(render_ok)}")
    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / "clip.mp4"
        write_clip(clip, None, get_scene("clean"), frames=SIM_FRAMES)
        result = sim(None, clip, profile="green", frames=SIM_FRAMES, fps=10)
    sim_ok = result.fps > SIM_TARGET_FPS
    print(f"   sim --profile green, {result.snapshots} frames: {result.seconds:.2f} s, "
          f"{result.fps:.0f} frames/s (target > {SIM_TARGET_FPS:g}): {verdict(sim_ok)}")
    return MET if render_ok and sim_ok else MISSED


if __name__ == "__main__":
    sys.exit(1 if main() is MISSED else 0)
