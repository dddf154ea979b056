"""Run every benchmark module's main() in turn (or the ones named on the command line).

A benchmark's main() returns what became of its targets (see benchmarks/__init__.py):
``MET`` (True), ``MISSED`` (False), ``SKIPPED`` (None: what it measures is absent here, e.g.
../shared/data) or ``REPORT`` (numbers only, no target). Only a missed target fails the run.

Speed on a shared 2-core machine depends on what else runs: after each benchmark this prints
how much of the CPUs other processes used meanwhile (from /proc/stat, less this process's
own time), and flags a busy machine, where a miss may be the load and not the code.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import resource
import sys
import time

import benchmarks
from benchmarks import MET, MISSED, REPORT, SKIPPED

_WORDS = {MET: "met", MISSED: "MISSED", SKIPPED: "skipped", REPORT: "report only (no target)"}
BUSY = 0.2  # other processes' share of all CPUs above which a run is flagged


def _cpu_seconds() -> tuple[float, float] | None:
    """(busy CPU seconds of the whole machine, of this process and its waited-for children)."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    tick = os.sysconf("SC_CLK_TCK")
    busy = (sum(fields[:8]) - fields[3] - fields[4]) / tick  # all but idle and iowait
    own = sum(getattr(resource.getrusage(who), k) for who in
              (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN) for k in ("ru_utime", "ru_stime"))
    return busy, own


def _others_share(before, after, seconds: float) -> float | None:
    """Share of all CPUs that other processes used between two _cpu_seconds() readings."""
    if before is None or after is None or seconds <= 0:
        return None
    others = (after[0] - before[0]) - (after[1] - before[1])
    return max(0.0, others) / (seconds * (os.cpu_count() or 1))


def main(argv: list[str]) -> int:
    names = sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__)
                   if m.name.startswith("bench_"))
    if argv:
        names = [n for n in names if any(a in n for a in argv)]
    outcomes: dict[str, object] = {}
    busy: list[str] = []
    for name in names:
        print(f"== {name}", flush=True)
        start, cpu = time.perf_counter(), _cpu_seconds()
        try:
            module = importlib.import_module(f"benchmarks.{name}")
            outcome = module.main()
        except Exception as exc:  # one broken benchmark must not hide the others' numbers
            print(f"   failed: {type(exc).__name__}: {exc}")
            outcome = MISSED
        if outcome not in _WORDS:  # anything else is a bug in the benchmark: say so
            print(f"   main() returned {outcome!r}, not MET/MISSED/SKIPPED/REPORT")
            outcome = MISSED
        outcomes[name] = outcome
        seconds = time.perf_counter() - start
        share = _others_share(cpu, _cpu_seconds(), seconds)
        load = "" if share is None else f"; other processes used {share:.0%} of the CPUs"
        if share is not None and share > BUSY:
            busy.append(name)
            load += " (busy machine: its speed numbers are not comparable)"
        print(f"   -> {_WORDS[outcome]} ({seconds:.1f} s{load})\n", flush=True)
    width = max((len(n) for n in outcomes), default=0)
    print("summary:")
    for name, outcome in outcomes.items():
        print(f"   {name:{width}s}  {_WORDS[outcome]}" + ("  (busy machine)" * (name in busy)))
    missed = [n for n, o in outcomes.items() if o is MISSED]
    if missed:
        print("targets missed: " + ", ".join(missed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
