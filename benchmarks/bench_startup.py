"""Start-up: `balloon --help` and `balloon eval` up to its first frames, in fresh processes;
and the whole-run speed of eval on a 3,000-frame clip of the real frames, start-up included.

- ``--help``: the median wall time of 7 runs of the console script (target <= 0.25 s);
- ``eval`` ready: the median wall time of 7 whole runs of ``balloon eval`` on a 2-frame clip
  (opening, imports, profile, the first frames, the report: an upper bound of the time to
  be ready to read frames; target <= 0.4 s);
- real frames: the 92 Nicla frames looped into a 3,000-frame mp4v clip (320x240), scored
  with the shipped ``green.toml`` (HQVGA, so every frame is resized): ``balloon eval``'s
  whole run (a fresh process) against OpenCV decoding the same file in a fresh process
  (``python -c``, imports included), median of 3 alternated runs (target >= 0.6).

Every command runs with Python's bytecode cache, as a user's install has it (pip writes the
``.pyc`` files; the first, warm-up run writes any missing): ``PYTHONDONTWRITEBYTECODE`` is
removed from the commands' environment, since without the cache every start compiles the
package's sources again (this machine sets it: 2-frame eval 0.31-0.36 s instead of
0.23-0.25 s, ``--help`` 0.16 s instead of 0.11 s).

Run: ``.venv/bin/python benchmarks/bench_startup.py`` (or ``python -m benchmarks startup``).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a plain script
    sys.path.insert(0, str(ROOT))

from benchmarks import MET, MISSED, verdict  # noqa: E402

BIN = Path(sys.executable).parent
REAL = ROOT.parent / "shared" / "data" / "nicla_frames"
HELP_TARGET, EVAL_TARGET, RATIO_TARGET = 0.25, 0.4, 0.6
#: The commands' environment: this one, with the bytecode cache on (see the docstring).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=ENV)
    return time.perf_counter() - t0


def _median(cmd: list[str], n: int = 7) -> float:
    _wall(cmd)  # warm the page cache
    return statistics.median(_wall(cmd) for _ in range(n))


def _real_clip(path: Path, frames: int = 3000) -> Path | None:
    import cv2

    images = [cv2.imread(str(p)) for p in sorted(REAL.glob("*.jpg"))]
    if not images:
        return None
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 240))
    for i in range(frames):
        writer.write(images[i % len(images)])
    writer.release()
    return path


DECODE = ("import cv2, sys\ncap = cv2.VideoCapture(sys.argv[1])\nn = 0\n"
          "while cap.grab():\n    cap.retrieve()\n    n += 1\nprint(n)\n")


def main():
    balloon = str(BIN / "balloon")
    ok = True
    help_s = _median([balloon, "--help"])
    ok &= help_s <= HELP_TARGET
    print(f"   balloon --help: {help_s:.3f} s (target <= {HELP_TARGET} s): "
          f"{verdict(help_s <= HELP_TARGET)}")
    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / "two.mp4"
        subprocess.run([balloon, "synth", "-o", str(clip), "--frames", "2", "--scene", "clean"],
                       check=True, capture_output=True, env=ENV)
        eval_s = _median([balloon, "eval", str(clip), "--profile",
                          str(ROOT / "profiles" / "green-samples.toml"), "--json"])
        ok &= eval_s <= EVAL_TARGET
        print(f"   balloon eval, 2 frames, whole run: {eval_s:.3f} s (target <= "
              f"{EVAL_TARGET} s): {verdict(eval_s <= EVAL_TARGET)}")
        real = _real_clip(Path(tmp) / "real.mp4")
        if real is None:
            print("   real-frame clip: skipped (../shared/data not beside this checkout)")
            return MET if ok else MISSED
        evals, decodes = [], []
        for _ in range(3):
            decodes.append(_wall([sys.executable, "-c", DECODE, str(real)]))
            evals.append(_wall([balloon, "eval", str(real), "--profile", "green", "--json"]))
        d, e = statistics.median(decodes), statistics.median(evals)
        ratio = d / e
        ok &= ratio >= RATIO_TARGET
        print(f"   3,000 real frames (resized to HQVGA, green.toml): eval {e:.2f} s, decode "
              f"only {d:.2f} s, whole-run ratio {ratio:.2f} (target >= {RATIO_TARGET}): "
              f"{verdict(ratio >= RATIO_TARGET)}")
    return MET if ok else MISSED


if __name__ == "__main__":
    sys.exit(1 if main() is MISSED else 0)
