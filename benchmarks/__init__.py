"""Speed and memory benchmarks: `make bench` runs every `bench_*.py` here (`python -m benchmarks`).

Each module's ``main()`` returns one of these; ``python -m benchmarks`` prints it for every
benchmark and fails only on ``MISSED``.
"""

MET = True        # every target it checks was met
MISSED = False    # at least one target was missed
SKIPPED = None    # it could not run here (what it measures is absent): neither met nor missed
REPORT = "report"  # it prints numbers and has no target


def verdict(ok: bool | None) -> str:
    """How one target's line ends: ``met``, ``MISSED`` or ``skipped`` (None)."""
    return "skipped" if ok is None else "met" if ok else "MISSED"
