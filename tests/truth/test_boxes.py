"""Boxes files: the scene of each labelled frame (a scene column, or frame-number gaps)."""

from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli.errors import TruthError
from balloon_cli.truth.boxes import load_boxes, scenes

NICLA_BOXES = Path(__file__).resolve().parents[1] / "data" / "nicla_boxes.csv"


def _write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "boxes.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_scenes_split_at_frame_number_gaps(tmp_path):
    rows = ["file,label,x,y,w,h"] + [f"img_{n:04d}.jpg,green,1,1,5,5"
                                     for n in (1, 2, 12, 13, 30, 31, 200)]
    table = load_boxes(_write(tmp_path, rows))
    assert scenes(table) == {"0001-0013": ["img_0001.jpg", "img_0002.jpg", "img_0012.jpg",
                                           "img_0013.jpg"],
                             "0030-0031": ["img_0030.jpg", "img_0031.jpg"],
                             "0200-0200": ["img_0200.jpg"]}
    # a jump of exactly `gap` stays in the scene, one more starts a new one
    assert list(scenes(table, gap=9)) == ["0001-0002", "0012-0013", "0030-0031", "0200-0200"]
    assert len(scenes(table, gap=1000)) == 1
    with pytest.raises(TruthError, match="--scene-gap = 0 is invalid"):
        scenes(table, gap=0)


def test_a_scene_column_wins_over_the_gaps(tmp_path):
    rows = ["file,label,x,y,w,h,scene", "a_1.jpg,green,1,1,5,5,hall",
            "a_1.jpg,red,9,9,5,5,hall", "a_2.jpg,none,0,0,0,0,arena",
            "a_50.jpg,green,1,1,5,5,hall"]
    table = load_boxes(_write(tmp_path, rows))
    assert scenes(table) == {"hall": ["a_1.jpg", "a_50.jpg"], "arena": ["a_2.jpg"]}


def test_scene_column_errors(tmp_path):
    bad = ["file,label,x,y,w,h,scene", "a_1.jpg,green,1,1,5,5,hall",
           "a_1.jpg,red,9,9,5,5,arena"]
    with pytest.raises(TruthError, match="line 3: frame a_1.jpg is in scene 'hall' on an "
                                         "earlier line, here 'arena'"):
        load_boxes(_write(tmp_path, bad))
    with pytest.raises(TruthError, match="line 2: empty scene"):
        load_boxes(_write(tmp_path, ["file,label,x,y,w,h,scene", "a_1.jpg,green,1,1,5,5,"]))
    table = load_boxes(_write(tmp_path, ["file,label,x,y,w,h", "left.jpg,green,1,1,5,5"]))
    with pytest.raises(TruthError, match="frame 'left.jpg' has no number"):
        scenes(table)


def test_the_public_labels_hold_the_three_recorded_scenes():
    groups = scenes(load_boxes(NICLA_BOXES))
    assert {k: len(v) for k, v in groups.items()} == {"0001-0035": 35, "0071-0088": 18,
                                                      "0121-0165": 39}
