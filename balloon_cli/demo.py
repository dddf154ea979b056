"""`make demo`: the whole workflow on data the project makes itself (no camera, no ../shared).

Run as ``python -m balloon_cli.demo OUTDIR``. Each step prints the `balloon` command it
runs, then that command's own output, so what you see is what you would type.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from balloon_cli.samples import write_csv


def _step(title: str) -> None:
    print(f"\n=== {title}", flush=True)


def _balloon(*args: str) -> None:
    print("$ balloon " + " ".join(shlex.quote(a) for a in args), flush=True)
    result = subprocess.run([sys.executable, "-m", "balloon_cli", *args])
    if result.returncode != 0:
        print(f"demo: `balloon {args[0]}` failed with exit code {result.returncode}",
              file=sys.stderr)
        raise SystemExit(result.returncode)


def _demo_samples(path: Path) -> int:
    """Samples shaped like a green foil balloon's (a, b) cell means, plus a few stray cells."""
    rng = np.random.default_rng(2026)
    balloon = rng.multivariate_normal([-23.0, 15.3], [[34.0, -32.5], [-32.5, 55.0]], size=3000)
    strays = rng.uniform([-60, -40], [20, 60], size=(60, 2))  # background cells caught by the ROI
    ab = np.floor(np.vstack([balloon, strays]))
    n = ab.shape[0]
    write_csv(path, ab, {"frame": list(np.arange(n) // 9), "side": ["center"] * n})
    return n


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "out/demo")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    _step("1. samples (on a camera: balloon sample --side center -o green.csv)")
    csv_path = out / "green.csv"
    n = _demo_samples(csv_path)
    print(f"wrote {n} synthetic A/B samples to {csv_path}")

    _step("2. fit the colour model into a profile")
    profile = out / "green.toml"
    plot = out / "green_fit.png"
    if profile.exists():
        profile.unlink()  # start from the seed's defaults on every run
    _balloon("fit", str(csv_path), "-o", str(profile), "--name", "green", "--robust",
             "--plot", str(plot))

    _step("3. the profile the camera and `balloon eval` will use")
    _balloon("profile", "show", str(profile))

    print(f"\ndemo finished in {time.perf_counter() - started:.1f} s; files in {out}/ "
          f"(open {plot} to see the fit)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
