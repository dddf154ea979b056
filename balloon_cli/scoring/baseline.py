"""The tracking-quality baseline: scores of the named synth suite, committed as a file.

:func:`compute` renders the scenes :data:`SCENES` (:data:`FRAMES` frames each, QVGA, their
fixed seeds; lossless BMP frames, which are faster to write and read than PNG, plus the
synth truth CSV) into a scratch directory, runs ``balloon eval`` on each with the
profile and its legacy variant, and scores them against the scenes' exact truth.
:func:`regressions` compares that to the committed file with :data:`TOLERANCE` (by metric
kind: shares, pixels, frames, counts). ``tests/scoring/test_baseline.py`` fails when any score
got worse than the baseline by more than its tolerance.

Update the committed numbers on purpose (after a change that moves them, reviewed):

    .venv/bin/python -m balloon_cli.scoring.baseline --update   # rewrites tests/data/baseline.json
    BALLOON_UPDATE_BASELINE=1 .venv/bin/python -m pytest tests/scoring/test_baseline.py  # the same

``python -m balloon_cli.scoring.baseline`` alone prints the comparison and exits 1 on a
regression.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.errors import OutputError
from balloon_cli.fsio import atomic_write_text
from balloon_cli.scoring.eval import evaluate, legacy_profile
from balloon_cli.scoring.metrics import METRICS

SCHEMA_VERSION = 1
SCENES = ("clean", "occlusion", "crossing", "white-wall")
FRAMES = 150
#: Allowed worsening by metric kind (absolute).
TOLERANCE: Mapping[str, float] = {"rate": 0.02, "px": 2.0, "frames": 2.0, "count": 1.0}
REPO = Path(__file__).resolve().parents[2]
DEFAULT_PATH = REPO / "tests" / "data" / "baseline.json"
DEFAULT_PROFILE = REPO / "profiles" / "green-samples.toml"
RUNS = ("default", "legacy")


def compute(profile: profiles.Profile | str | os.PathLike[str] = DEFAULT_PROFILE,
            workdir: str | os.PathLike[str] | None = None, *,
            scenes: Sequence[str] = SCENES, frames: int = FRAMES, legacy: bool = True,
            progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Score the suite.

    Args:
        profile: the profile (default ``profiles/green-samples.toml``, the seed's fit: its
            colour model holds the synthetic foil; the recommended green.toml is fitted to
            the real Nicla frames).
        workdir: where to render the clips (a temporary directory when None).
        scenes, frames: which scenes, how long.
        legacy: also score :func:`~balloon_cli.scoring.eval.legacy_profile` of it.
        progress: called with ``"scene/run"`` before each evaluation.

    Returns:
        The baseline document: ``{"schema_version", "frames", "size", "profile",
        "tolerance", "scenes": {scene: {run: {metric: value}}}}``.
    """
    from balloon_cli.synth import get_scene

    prof = profile if isinstance(profile, profiles.Profile) else profiles.load_named(profile)
    variants = {"default": prof}
    if legacy:
        variants["legacy"] = legacy_profile(prof)
    with tempfile.TemporaryDirectory(prefix="balloon-baseline-") as scratch:
        root = Path(workdir) if workdir is not None else Path(scratch)
        result: dict[str, Any] = {}
        for name in scenes:
            clip = root / name
            truth = root / f"{name}.csv"
            render_bmp(get_scene(name), frames, clip, truth)
            result[name] = {}
            for run, p in variants.items():
                if progress is not None:
                    progress(f"{name}/{run}")
                report = evaluate(clip, p, truth=truth)
                assert report.scores is not None
                result[name][run] = {k: _round(v) for k, v in report.scores.summary().items()}
    return {"schema_version": SCHEMA_VERSION, "frames": frames, "size": "QVGA",
            "profile": prof.name, "tolerance": dict(TOLERANCE), "scenes": result}


def render_bmp(scene: Any, frames: int, directory: Path, truth_path: Path) -> None:
    """`frames` frames of `scene` as ``frame_0000.bmp`` … in `directory`, and the synth truth
    CSV (same columns and values as ``balloon synth``)."""
    import cv2

    from balloon_cli.synth import TRUTH_COLUMNS, Renderer, truth_row

    directory.mkdir(parents=True, exist_ok=True)
    renderer = Renderer(scene, frames)
    lines = [",".join(TRUTH_COLUMNS)]
    for i in range(frames):
        frame_bgr, t = renderer.render(i)
        if not cv2.imwrite(str(directory / f"frame_{i:04d}.bmp"), frame_bgr):
            raise OutputError(f"cannot write {directory / f'frame_{i:04d}.bmp'}")
        lines.append(truth_row(t))
    atomic_write_text(truth_path, "\n".join(lines) + "\n")


def _round(v: float | None) -> float | None:
    return None if v is None else round(float(v), 4)


def regressions(baseline: Mapping[str, Any], current: Mapping[str, Any],
                tolerance: Mapping[str, float] | None = None) -> list[str]:
    """One line per score that is worse than `baseline` by more than its tolerance.

    A scene, run or metric in `baseline` but missing from `current` is a regression too; a
    score that became undefined (None) is one when it was defined before.
    """
    tol = dict(TOLERANCE)
    tol.update(baseline.get("tolerance", {}))
    if tolerance:
        tol.update(tolerance)
    out = []
    for scene, runs in baseline.get("scenes", {}).items():
        for run, values in runs.items():
            now = current.get("scenes", {}).get(scene, {}).get(run)
            if now is None:
                out.append(f"{scene}/{run}: not computed")
                continue
            for metric, old in values.items():
                m = METRICS.get(metric)
                if m is None or old is None:
                    continue
                new = now.get(metric)
                t = tol[m.kind]
                if new is None:
                    out.append(f"{scene}/{run}: {metric} is now undefined "
                               f"(baseline {old:g})")
                    continue
                worse = (old - new) if m.higher_is_better else (new - old)
                if worse > t + 1e-9:
                    out.append(f"{scene}/{run}: {metric} got worse: baseline {old:g}, now "
                               f"{new:g} ({'-' if m.higher_is_better else '+'}{worse:.4g}, "
                               f"tolerance {t:g})")
    return out


def improvements(baseline: Mapping[str, Any], current: Mapping[str, Any]) -> list[str]:
    """Scores now better than the baseline by more than the tolerance (worth an update)."""
    tol = dict(TOLERANCE)
    tol.update(baseline.get("tolerance", {}))
    out = []
    for scene, runs in current.get("scenes", {}).items():
        for run, values in runs.items():
            old_values = baseline.get("scenes", {}).get(scene, {}).get(run, {})
            for metric, new in values.items():
                old = old_values.get(metric)
                m = METRICS.get(metric)
                if m is None or old is None or new is None:
                    continue
                better = (new - old) if m.higher_is_better else (old - new)
                if better > tol[m.kind] + 1e-9:
                    out.append(f"{scene}/{run}: {metric} improved: baseline {old:g}, "
                               f"now {new:g}")
    return out


def load(path: str | os.PathLike[str] = DEFAULT_PATH) -> dict[str, Any]:
    """Read a baseline file."""
    return json.loads(Path(path).read_text(encoding="utf-8"))


def dump(data: Mapping[str, Any], path: str | os.PathLike[str] = DEFAULT_PATH) -> None:
    """Write a baseline file atomically (sorted, 2-space JSON, one trailing newline)."""
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


def _table(data: Mapping[str, Any]) -> str:
    names = [n for n in METRICS]
    lines = ["scene/run".ljust(20) + " ".join(n[:12].rjust(12) for n in names)]
    for scene, runs in data["scenes"].items():
        for run, values in runs.items():
            cells = []
            for n in names:
                v = values.get(n)
                cells.append(("–" if v is None or (isinstance(v, float) and math.isnan(v))
                              else f"{v:.4g}").rjust(12))
            lines.append(f"{scene}/{run}".ljust(20) + " ".join(cells))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m balloon_cli.scoring.baseline [--update] [--file F] [--profile P]``."""
    ap = argparse.ArgumentParser(prog="python -m balloon_cli.scoring.baseline",
                                 description="Recompute the synth-suite quality baseline.")
    ap.add_argument("--update", action="store_true", help="rewrite the baseline file")
    ap.add_argument("--file", default=str(DEFAULT_PATH), help="baseline file (%(default)s)")
    ap.add_argument("--profile", default=str(DEFAULT_PROFILE), help="profile (%(default)s)")
    args = ap.parse_args(argv)
    current = compute(args.profile, progress=lambda s: print(f"scoring {s}", file=sys.stderr))
    print(_table(current))
    if args.update:
        dump(current, args.file)
        print(f"wrote {args.file}")
        return 0
    if not Path(args.file).exists():
        print(f"no baseline at {args.file}; run with --update", file=sys.stderr)
        return 1
    bad = regressions(load(args.file), current)
    for line in bad:
        print(f"REGRESSION {line}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
