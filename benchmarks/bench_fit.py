"""`balloon fit` on 1,000,000 samples: target < 2 s on the 2-core machine (parse + fit + write)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from balloon_cli.colour.fit import fit_files
from balloon_cli.colour.gaussian import fit_gaussian
from balloon_cli.colour.samples import write_csv

N = 1_000_000
TARGET_S = 2.0


def main() -> bool:
    rng = np.random.default_rng(0)
    ab = rng.multivariate_normal([-23, 15], [[34, -32], [-32, 55]], size=N).round()
    with tempfile.TemporaryDirectory() as tmp:
        csv_path = Path(tmp) / "million.csv"
        write_csv(csv_path, ab)
        start = time.perf_counter()
        fit_gaussian(ab, 0.2)
        fit_only = time.perf_counter() - start
        start = time.perf_counter()
        fit_files([csv_path], output=str(Path(tmp) / "p.toml"))
        end_to_end = time.perf_counter() - start
        start = time.perf_counter()
        fit_files([csv_path], output=str(Path(tmp) / "r.toml"), robust=True)
        robust = time.perf_counter() - start
    ok = end_to_end < TARGET_S
    print(f"fit_gaussian, {N:,} samples in memory: {fit_only * 1000:8.1f} ms")
    print(f"fit_files (read CSV + fit + write), {N:,}: {end_to_end * 1000:8.1f} ms  "
          f"target < {TARGET_S:.0f} s: {'met' if ok else 'MISSED'}")
    print(f"fit_files --robust, {N:,}: {robust * 1000:8.1f} ms")
    return ok


if __name__ == "__main__":
    raise SystemExit(0 if main() else 1)
