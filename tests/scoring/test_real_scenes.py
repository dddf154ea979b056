"""The recipe that ships, left one scene out on the 92 labelled real Nicla frames.

Issue 13's bar: over the three held-out scenes together at least 90 % of the frames with a
green balloon hit and no false lock, and in every scene at least the seed's hits and at most
its false locks. The numbers are pinned so that a change that moves them is seen (README,
"Results on real Nicla Vision frames"). Skipped without ../shared/data.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from balloon_cli import profile as P
from balloon_cli.scoring import recipe
from balloon_cli.scoring.eval import legacy_profile
from balloon_cli.scoring.scenes import fixed, group, leave_one_scene_out
from balloon_cli.truth.boxes import load_boxes, load_frames, scenes

pytestmark = pytest.mark.shared_data
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def data(shared_data):
    table = load_boxes(REPO / "tests" / "data" / "nicla_boxes.csv")
    frames = load_frames(shared_data / "nicla_frames", table)
    return table, frames, group(frames, {k: s for s, ks in scenes(table).items() for k in ks})


def _hfm(report):
    return {s.scene: (s.held.hits, s.held.false_locks, s.held.misses) for s in report.scenes}


def test_the_recipe_beats_the_seed_on_every_scene_it_was_not_made_from(data):
    _, _, by_scene = data
    seed = fixed(by_scene, legacy_profile(P.load(REPO / "profiles" / "green-samples.toml")))
    made = leave_one_scene_out(by_scene, lambda frames: recipe.make(frames, "green"))
    assert _hfm(seed) == {"0001-0035": (31, 1, 3), "0071-0088": (12, 2, 4),
                          "0121-0165": (26, 1, 11)}
    assert _hfm(made) == {"0001-0035": (35, 0, 0), "0071-0088": (18, 0, 0),
                          "0121-0165": (36, 0, 1)}
    assert made.targets == 90 and made.hit_rate >= 0.9 and made.false_locks == 0
    for ours, theirs in zip(made.scenes, seed.scenes):
        assert ours.held.hits >= theirs.held.hits
        assert ours.held.false_locks <= theirs.held.false_locks


def _without_ceiling(label):
    def make(frames):
        prof = recipe.make(frames, label)
        return prof.with_colour(dataclasses.replace(prof.require_colour(), l_mean_max=0))
    return make


def test_purple_made_the_same_way(data):
    _, _, by_scene = data
    made = leave_one_scene_out(by_scene, lambda frames: recipe.make(frames, "purple"),
                               label="purple")
    # no target was set for purple: pinned as measured (README), far from green's
    assert _hfm(made) == {"0001-0035": (5, 3, 10), "0071-0088": (0, 1, 0),
                          "0121-0165": (23, 1, 12)}
    assert made.targets == 51
    # the L ceiling, fitted per fold from the other scenes' boxes, took out 15 of the 20
    # false locks (bright windows, ceilings, the curtain) for 2 hits
    before = leave_one_scene_out(by_scene, _without_ceiling("purple"), label="purple")
    assert _hfm(before) == {"0001-0035": (6, 10, 7), "0071-0088": (0, 6, 0),
                            "0121-0165": (24, 4, 9)}


def test_the_l_ceiling_changes_nothing_for_green(data):
    _, _, by_scene = data
    with_it = leave_one_scene_out(by_scene, lambda frames: recipe.make(frames, "green"))
    without = leave_one_scene_out(by_scene, _without_ceiling("green"))
    assert _hfm(with_it) == _hfm(without)


@pytest.mark.parametrize("name", sorted(recipe.SHIPPED))
def test_the_shipped_profiles_are_what_the_recipe_makes(data, name):
    table, frames, _ = data
    text = recipe.render(name, frames, [P.Source(file="nicla_boxes.csv", sha256=table.sha256)])
    path = REPO / "profiles" / f"{name}.toml"
    assert P.loads(text) == P.load(path)
    assert path.read_text(encoding="utf-8") == text, \
        "remake it: python -m balloon_cli.scoring.recipe --write"
    assert P.load(path).detector.highlight_min == recipe.HIGHLIGHT_MIN
    assert P.load(path).target_names == recipe.SHIPPED[name]


def test_the_two_target_profile_holds_the_single_profiles_models():
    both = P.load(REPO / "profiles" / "balloons.toml")
    for label in ("green", "purple"):
        assert both.require_colour(label) == P.load(REPO / "profiles" / f"{label}.toml").colour
    assert both.active_name == "green" and both.output.uart == P.Uart(4, 115200, "binary")
