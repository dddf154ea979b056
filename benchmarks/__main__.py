"""Run every benchmark module's main() in turn (or the ones named on the command line)."""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time

import benchmarks


def main(argv: list[str]) -> int:
    names = sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__)
                   if m.name.startswith("bench_"))
    if argv:
        names = [n for n in names if any(a in n for a in argv)]
    failed = []
    for name in names:
        print(f"== {name}", flush=True)
        start = time.perf_counter()
        try:
            module = importlib.import_module(f"benchmarks.{name}")
            ok = module.main()
        except Exception as exc:  # one broken benchmark must not hide the others' numbers
            print(f"   failed: {type(exc).__name__}: {exc}")
            ok = False
        print(f"   ({time.perf_counter() - start:.1f} s)\n", flush=True)
        if ok is False:
            failed.append(name)
    if failed:
        print("targets missed: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
