"""`balloon fit --check-scenes`: the same fit, made without each scene in turn, scored on
the scene left out."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from balloon_cli import profile as P
from balloon_cli.colour.fit import frames_colour, profile_from_frames
from balloon_cli.colour.samples import read_samples, write_csv
from balloon_cli.scoring.scenes import group, leave_one_scene_out
from balloon_cli.truth.boxes import load_boxes, load_frames, scenes

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def two_spots(tmp_path):
    """Eight stills in two scenes (frames 1-4 and 41-44): a green disc, boxed, and a white
    patch on grey in the first; a darker, bluer green disc and a pale green wall patch in
    the second, so a fit made at one spot does worse at the other."""
    frames = tmp_path / "spots"
    frames.mkdir()
    rows = ["file,label,x,y,w,h"]
    spots = [(1, (80, 90)), (2, (200, 150)), (3, (150, 110)), (4, (240, 80)),
             (41, (100, 170)), (42, (180, 60)), (43, (250, 170)), (44, (90, 80))]
    for k, (n, (x, y)) in enumerate(spots):
        f = np.full((240, 320, 3), (110, 110, 110), np.uint8)
        second = n > 40
        patch = (150, 200, 160) if second else (235, 240, 238)
        cv2.rectangle(f, (10 + 20 * (k % 4), 10), (90 + 20 * (k % 4), 60), patch, -1)
        cv2.circle(f, (x, y), 34, (90, 140, 30) if second else (60, 170, 40), -1)
        cv2.imwrite(str(frames / f"image_{n:04d}.png"), f)
        rows.append(f"image_{n:04d}.png,green,{x - 34},{y - 34},68,68")
    boxes = tmp_path / "spots.csv"
    boxes.write_text("\n".join(rows) + "\n")
    return frames, boxes


def _pooled(d):
    return d["pooled"]["hits"], d["pooled"]["false_locks"], d["pooled"]["misses"]


def test_check_scenes_is_leave_one_scene_out_of_this_fit(cli, two_spots, tmp_path,
                                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    frames, boxes = two_spots
    white = tmp_path / "white.csv"
    write_csv(white, np.random.default_rng(2).multivariate_normal([-2, 3], [[4, 0], [0, 4]],
                                                                  size=300).round())
    r = cli("fit", "--frames", frames, "--boxes", boxes, "--background", white,
            "--background-weight", "2", "--l-ceiling", "--check-scenes", "-o", "spot", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    got = data["scenes"]
    assert [s["scene"] for s in got["scenes"]] == ["0001-0004", "0041-0044"]
    assert all(s["targets"] == 4 and s["held"]["frames"] == 4 for s in got["scenes"])
    written = P.load(tmp_path / "profiles" / "spot.toml")
    # the check refits what fit wrote: on every frame, the same colour model
    table = load_boxes(boxes)
    stills = load_frames(frames, table)
    extra = read_samples([white]).ab
    again = frames_colour(stills, written, background=extra, l_ceiling=True,
                          background_weight=2.0)
    assert dataclasses_equal(again, written.colour)
    # and its scores are leave-one-scene-out of that fit, made here another way
    by = group(stills, {k: s for s, ks in scenes(table).items() for k in ks})

    def recipe(others):
        colour = frames_colour(others, written, background=extra, l_ceiling=True,
                               background_weight=2.0)
        return written.with_colour(colour)

    want = leave_one_scene_out(by, recipe, name=written.name).to_dict()
    warnings = got.pop("warnings")
    assert got == want
    assert warnings == [f"scene {s}: the green balloon found in 0 of the 4 frames that have "
                        f"one, when the fit is made without it: the other scenes do not show "
                        f"how it looks there; label more frames like it"
                        for s in ("0001-0004", "0041-0044")]
    # the spots differ: the fit finds every disc of the frames it was made from, but a fit
    # made at one spot finds none at the other, which is what the check is there to show
    from balloon_cli.scoring.stills import score_stills

    inside = score_stills(stills, written)
    assert (inside.hits, inside.false_locks) == (8, 0)
    assert _pooled(got) == (0, 0, 8)


def test_check_scenes_scores_the_target_it_fits(cli, two_spots, tmp_path, monkeypatch):
    """In a profile of several targets, --target T: the check scores T (made active in each
    fold), not the profile's active target."""
    monkeypatch.chdir(tmp_path)
    frames, boxes = two_spots
    grey = tmp_path / "grey.csv"    # a first target that matches the grey background
    write_csv(grey, np.random.default_rng(5).normal(0, 1, (300, 2)).round())
    assert cli("fit", grey, "-o", tmp_path / "two.toml").exit_code == 0
    r = cli("fit", "--frames", frames, "--boxes", boxes, "--target", "disc",
            "--check-scenes", "-o", tmp_path / "two.toml", "--json")
    assert r.exit_code == 0, r.stderr
    written = P.load(tmp_path / "two.toml")
    assert written.target_names == ("two", "disc") and written.active_name == "two"
    table = load_boxes(boxes)
    stills = load_frames(frames, table)
    by = group(stills, {k: s for s, ks in scenes(table).items() for k in ks})

    def recipe(others):
        colour = frames_colour(others, written, background_weight=1.0)
        return written.with_colour(colour, "disc").with_active("disc")

    got = json.loads(r.stdout)["scenes"]
    got.pop("warnings")
    assert got == leave_one_scene_out(by, recipe, name=written.name).to_dict()
    # the active target, the grey one, would have been another story
    grey_scores = leave_one_scene_out(by, lambda others: written, name=written.name)
    assert got != grey_scores.to_dict()


def dataclasses_equal(a, b):
    """Colour models equal but for their sources (the check's refits record none)."""
    import dataclasses

    strip = {"sources": ()}
    bg_a = a.background and dataclasses.replace(a.background, sources=())
    bg_b = b.background and dataclasses.replace(b.background, sources=())
    return dataclasses.replace(a, background=bg_a, **strip) == \
        dataclasses.replace(b, background=bg_b, **strip)


def test_check_scenes_text_report_and_refusals(cli, two_spots, stills, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    frames, boxes = two_spots
    r = cli("fit", "--frames", frames, "--boxes", boxes, "--check-scenes", "-o", "spot")
    assert r.exit_code == 0, r.stderr
    assert "the same fit without each scene" in r.stdout
    assert "0041-0044" in r.stdout and "all scenes" in r.stdout and "hit rate" in r.stdout
    assert r.stderr.count("balloon: warning: scene 00") == 2
    # one scene: nothing to leave out; said before anything is written
    one_frames, one_boxes = stills
    r = cli("fit", "--frames", one_frames, "--boxes", one_boxes, "--check-scenes", "-o", "one")
    assert r.exit_code == 1 and "holds one scene (0001-0006): nothing to leave out" in r.stderr
    assert not (tmp_path / "profiles" / "one.toml").exists()
    # only a fit from frames alone can be refitted without a scene
    write_csv(tmp_path / "s.csv", np.zeros((10, 2)) + [[-20, 15]])
    for extra in (["s.csv"], ["--holdout-every", "3"]):
        r = cli("fit", *extra, "--frames", frames, "--boxes", boxes, "--check-scenes")
        assert r.exit_code == 2 and "--check-scenes" in r.stderr
    r = cli("fit", "s.csv", "--check-scenes")
    assert r.exit_code == 2 and "--check-scenes" in r.stderr


@pytest.mark.shared_data
def test_check_scenes_on_the_real_frames_is_the_recipes_numbers(cli, shared_data, tmp_path,
                                                                 monkeypatch):
    """From the shipped green.toml (the recipe's detector settings), `fit --label purple
    --background-weight 2.5 --l-ceiling --check-scenes` gives the recipe's pinned purple
    leave-one-scene-out (tests/scoring/test_real_scenes.py)."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(REPO / "profiles" / "green.toml", tmp_path / "venue.toml")
    r = cli("fit", "--frames", shared_data / "nicla_frames", "--boxes",
            REPO / "tests" / "data" / "nicla_boxes.csv", "--label", "purple",
            "--background-weight", "2.5", "--l-ceiling", "--check-scenes", "-o",
            tmp_path / "venue.toml", "--json")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)["scenes"]
    assert {s["scene"]: (s["held"]["hits"], s["held"]["false_locks"], s["held"]["misses"])
            for s in got["scenes"]} == {"0001-0035": (5, 3, 10), "0071-0088": (0, 1, 0),
                                        "0121-0165": (23, 1, 12)}
    # every scene has false locks, and purple is found in under 80 % of the frames of two
    assert len(got["warnings"]) == 5
