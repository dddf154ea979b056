"""Leave one scene out: the recipe never sees the scene it is scored on."""

from __future__ import annotations

import pytest

from balloon_cli import profile as P
from balloon_cli.scoring.scenes import fixed, group, leave_one_scene_out
from balloon_cli.scoring.stills import score_stills
from balloon_cli.truth.boxes import load_boxes, load_frames, scenes


@pytest.fixture
def by_scene(stills, tmp_path):
    """The six stills as three scenes (a scene column: 0001-2, 0003-4, 0005-6)."""
    frames, boxes = stills
    lines = boxes.read_text().splitlines()
    named = [lines[0] + ",scene"] + [f"{line},s{(k // 2) + 1}" for k, line in
                                     enumerate(lines[1:])]
    path = tmp_path / "scened.csv"
    path.write_text("\n".join(named) + "\n")
    table = load_boxes(path)
    return group(load_frames(frames, table), {k: s for s, ks in scenes(table).items()
                                              for k in ks})


def test_each_scene_is_scored_by_a_profile_made_from_the_others(by_scene):
    good = P.Profile.new("g").with_colour(
        P.Colour(mean=(-70.0, 49.0), covariance=((30.0, 0.0), (0.0, 30.0))))
    blind = P.Profile.new("b").with_colour(
        P.Colour(mean=(60.0, -60.0), covariance=((4.0, 0.0), (0.0, 4.0))))
    seen = []

    def recipe(frames):
        names = {f.name for f in frames}
        seen.append(names)
        # a recipe that only works when it has seen image_0001: scene s1 must fail
        return good if "image_0001.png" in names else blind

    report = leave_one_scene_out(by_scene, recipe, name="r", tuning=True)
    assert [s.scene for s in report.scenes] == ["s1", "s2", "s3"]
    for scene, names in zip(report.scenes, seen):
        assert not names & {f.name for f in by_scene[scene.scene]}
        assert len(names) == 4
    assert [(s.held.hits, s.held.misses) for s in report.scenes] == [(0, 2), (2, 0), (2, 0)]
    assert report.scenes[0].tuning.hits == 0 and report.scenes[1].tuning.hits == 4
    assert (report.hits, report.targets, report.hit_rate) == (4, 6, 4 / 6)
    assert report.to_dict()["pooled"]["hits"] == 4


def test_fixed_scores_one_profile_on_every_scene(by_scene):
    good = P.Profile.new("g").with_colour(
        P.Colour(mean=(-70.0, 49.0), covariance=((30.0, 0.0), (0.0, 30.0))))
    report = fixed(by_scene, good)
    assert report.name == "g"
    for s in report.scenes:
        direct = score_stills(by_scene[s.scene], good)
        assert (s.held.hits, s.held.false_locks) == (direct.hits, direct.false_locks)


def test_one_scene_is_not_enough(by_scene):
    with pytest.raises(ValueError, match="at least two scenes, got 1"):
        leave_one_scene_out({"s1": by_scene["s1"]}, lambda frames: None)
