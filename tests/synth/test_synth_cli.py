"""`balloon synth`: options, outputs, listing, and one-line errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import pytest

from balloon_cli.synth import SCENES, TRUTH_COLUMNS


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def test_synth_writes_mp4_and_truth(cli, tmp_path: Path):
    r = cli("synth", "-o", "clip.mp4", "--truth", "truth.csv", "--scene", "crossing",
            "--frames", "20", "--seed", "4")
    assert r.exit_code == 0, r.stderr
    assert "synthetic clip → clip.mp4" in r.stdout and "crossing (seed 4)" in r.stdout
    assert "20 × 320×240 at 25 fps (mp4)" in r.stdout
    cap = cv2.VideoCapture(str(tmp_path / "clip.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 20
    cap.release()
    with open(tmp_path / "truth.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == TRUTH_COLUMNS and len(rows) == 21


def test_synth_png_sequence_with_options_and_json(cli, tmp_path: Path):
    r = cli("synth", "-o", "frames/", "--frames", "4", "--size", "hqvga", "--scene", "clean",
            "--occluders", "3", "--occluder-kinds", "hand,board", "--distractors", "2",
            "--distractor-colours", "red", "--noise", "0", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["kind"] == "png" and data["frames"] == 4 and data["resolution_wh"] == [240, 160]
    assert data["truth"].endswith("frames.csv")
    params = data["parameters"]
    assert params["occluders"] == 3.0 and params["occluder_kinds"] == ["hand", "board"]
    assert params["distractors"] == 2 and params["distractor_colours"] == ["red"]
    assert params["noise"] == 0.0 and params["background"] == "plain"  # the scene's own
    assert len(list((tmp_path / "frames").glob("frame_*.png"))) == 4
    assert (tmp_path / "frames.csv").is_file()


def test_same_seed_gives_identical_files(cli, tmp_path: Path):
    for name in ("a/", "b/"):
        assert cli("synth", "-o", name, "--scene", "arena", "--frames", "3").exit_code == 0
    for i in range(3):
        png = f"frame_{i:04d}.png"
        assert (tmp_path / "a" / png).read_bytes() == (tmp_path / "b" / png).read_bytes()
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_list_scenes(cli):
    r = cli("synth", "--list-scenes")
    assert r.exit_code == 0, r.stderr
    for scene in SCENES.values():
        assert scene.name in r.stdout and str(scene.seed) in r.stdout


def test_unknown_scene_is_one_line_naming_the_choices(cli, tmp_path: Path):
    r = cli("synth", "-o", "clip.mp4", "--scene", "nope")
    assert r.exit_code == 2   # a bad option value: usage error, the choices named
    assert r.stderr.strip().splitlines()[-1] == (
        "Error: Invalid value for '--scene': 'nope' is not one of "
        + ", ".join(f"'{n}'" for n in SCENES) + ".")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, line", [
    (["--size", "vga"], "balloon: error: unknown size 'VGA' (valid: QVGA, HQVGA)"),
    (["--occluder-kinds", "hand,foot"],
     "balloon: error: unknown occluder kind 'foot' (valid: hand, pole, board, balloon)"),
    (["-o", "clip.avi"], "balloon: error: cannot write clip.avi: unsupported video type '.avi' "
                         "(use a .mp4 file, or a directory ending in / for PNG frames)"),
])
def test_bad_options_give_one_line_errors(cli, args, line):
    base = [] if "-o" in args else ["-o", "clip.mp4"]
    r = cli("synth", *base, *args, "--frames", "2")
    assert r.exit_code == 1 and r.stderr == line + "\n"


def test_missing_output_is_a_usage_error(cli):
    r = cli("synth", "--scene", "clean")
    assert r.exit_code == 2
    assert r.stderr.startswith("balloon: error: missing option '-o' / '--output'")


def test_help_documents_the_truth_columns(cli):
    r = cli("synth", "--help")
    assert r.exit_code == 0
    for column in ("frame", "x,y,w,h", "visible", "cx,cy", "occluded_fraction"):
        assert column in r.stdout
