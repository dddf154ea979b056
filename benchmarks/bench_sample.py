"""`balloon sample` through the emulated camera (showing a held balloon, a looped clip):
pairs per second, with zero loss.

Target: >= 4,500 (a, b) pairs/s (ten times the seed's rate), every frame received.

This is the host's throughput (the sampling script's lines parsed and written to CSV) with
the emulated camera running as fast as this machine lets it, in virtual time. A real camera
sends 9 pairs a frame, so it is capped at its frame rate x 9 (270 pairs/s at 30 FPS): the
number says the host keeps up with any camera with room to spare, not what a camera gives.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script
    sys.path.insert(0, str(ROOT))

from balloon_cli import profile as profiles
from balloon_cli.colour.samples import read_samples
from balloon_cli.device import open_transport
from balloon_cli.firmware.sample import CELLS, CsvRecorder, run_sampling
from balloon_cli.synth import get_scene, write_clip
from benchmarks import MET, MISSED, verdict

FRAMES = 2000
TARGET_PAIRS_S = 4500
CAMERA_FPS = 30  # the emulated sensor's default rate; the real camera's is no higher here


def main():
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.csv"
        clip = Path(tmp) / "held.mp4"
        write_clip(clip, None, get_scene("clean", motion=0.0, fast_moves=0.0), frames=60)
        with open_transport(f"emu://nicla?video={clip}") as transport:
            start = time.perf_counter()
            run = run_sampling(transport, profiles.Profile.new("bench"), "center",
                               CsvRecorder(path), frames=FRAMES)
            seconds = time.perf_counter() - start
        if run.path is None:
            print(f"sample via emu://: no frame arrived ({run.stopped}: {run.error}): MISSED")
            return MISSED
        on_disk = read_samples(path).n
    pairs = run.frames * CELLS
    rate = pairs / seconds
    lossless = run.frames == FRAMES and run.garbled == 0 and on_disk == FRAMES * CELLS
    ok = rate >= TARGET_PAIRS_S and lossless
    print(f"sample via emu://: {run.frames} frames, {pairs:,} pairs in {seconds:.2f} s = "
          f"{rate:,.0f} pairs/s of host throughput (target >= {TARGET_PAIRS_S:,}); garbled "
          f"{run.garbled}, rows on disk {on_disk:,}: {verdict(ok)}")
    print(f"   (the emulator runs in virtual time, as fast as the host can take it; a real "
          f"camera sends {CELLS} pairs a frame, so at most {CAMERA_FPS} FPS x {CELLS} = "
          f"{CAMERA_FPS * CELLS} pairs/s)")
    return MET if ok else MISSED


if __name__ == "__main__":
    raise SystemExit(1 if main() is MISSED else 0)
