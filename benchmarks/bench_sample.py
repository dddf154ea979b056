"""`balloon sample` through the emulated camera (showing a held balloon, a looped clip):
pairs per second, with zero loss.

Target: >= 4,500 (a, b) pairs/s (ten times the seed's rate), every frame received.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from balloon_cli import profile as profiles
from balloon_cli.colour.samples import read_samples
from balloon_cli.device import open_transport
from balloon_cli.firmware.sample import CELLS, CsvRecorder, run_sampling
from balloon_cli.synth import get_scene, write_clip

FRAMES = 2000
TARGET_PAIRS_S = 4500


def main() -> bool:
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
            return False
        on_disk = read_samples(path).n
    pairs = run.frames * CELLS
    rate = pairs / seconds
    lossless = run.frames == FRAMES and run.garbled == 0 and on_disk == FRAMES * CELLS
    ok = rate >= TARGET_PAIRS_S and lossless
    print(f"sample via emu://: {run.frames} frames, {pairs:,} pairs in {seconds:.2f} s = "
          f"{rate:,.0f} pairs/s (target >= {TARGET_PAIRS_S:,}); garbled {run.garbled}, "
          f"rows on disk {on_disk:,}: {'ok' if ok else 'MISSED'}")
    return ok


if __name__ == "__main__":
    raise SystemExit(0 if main() else 1)
