"""The tracking-quality gate: the synth suite's scores must not get worse than
tests/data/baseline.json (profiles/green-samples.toml, default and legacy).

To accept new numbers on purpose (review the diff of the JSON):

    .venv/bin/python -m balloon_cli.scoring.baseline --update
    # or: BALLOON_UPDATE_BASELINE=1 .venv/bin/python -m pytest tests/scoring/test_baseline.py
"""

from __future__ import annotations

import os

import pytest

from balloon_cli.scoring import baseline
from balloon_cli.scoring.metrics import METRICS

from ..conftest import REPO, TEST_DATA

BASELINE = TEST_DATA / "baseline.json"
HOW = ("if the change is intended, update the baseline: "
       ".venv/bin/python -m balloon_cli.scoring.baseline --update "
       "(or BALLOON_UPDATE_BASELINE=1 pytest tests/scoring/test_baseline.py)")


def test_suite_scores_are_not_worse_than_the_baseline(tmp_path):
    current = baseline.compute(REPO / "profiles" / "green-samples.toml", tmp_path)
    if os.environ.get("BALLOON_UPDATE_BASELINE") == "1":
        baseline.dump(current, BASELINE)
        pytest.skip(f"wrote {BASELINE}")
    assert BASELINE.exists(), f"no {BASELINE}; {HOW}"
    committed = baseline.load(BASELINE)
    assert committed["frames"] == current["frames"] and \
        list(committed["scenes"]) == list(baseline.SCENES)
    bad = baseline.regressions(committed, current)
    assert not bad, "tracking quality regressed:\n  " + "\n  ".join(bad) + f"\n{HOW}"


def test_baseline_file_is_complete():
    data = baseline.load(BASELINE)
    assert data["schema_version"] == baseline.SCHEMA_VERSION
    for scene in baseline.SCENES:
        for run in baseline.RUNS:
            assert set(data["scenes"][scene][run]) == set(METRICS), (scene, run)


def _doc(**values):
    return {"tolerance": {"rate": 0.02, "px": 2.0, "frames": 2.0, "count": 1.0},
            "scenes": {"clean": {"default": values}}}


def test_regressions_name_scene_metric_baseline_and_new_value():
    old = _doc(precision20=0.9, centre_error_mean_px=10.0, target_switches=1, auc=0.5,
               reacquire_mean_frames=None, recall=0.8)
    new = _doc(precision20=0.87, centre_error_mean_px=12.5, target_switches=2, auc=0.49,
               reacquire_mean_frames=7.0, recall=None)
    assert baseline.regressions(old, new) == [
        "clean/default: precision20 got worse: baseline 0.9, now 0.87 (-0.03, tolerance 0.02)",
        ("clean/default: centre_error_mean_px got worse: baseline 10, now 12.5 (+2.5, "
        "tolerance 2)"),
        "clean/default: recall is now undefined (baseline 0.8)",
    ]
    assert baseline.regressions(old, {"scenes": {}}) == ["clean/default: not computed"]
    assert baseline.improvements(new, old) == [
        "clean/default: precision20 improved: baseline 0.87, now 0.9",
        "clean/default: centre_error_mean_px improved: baseline 12.5, now 10"]
