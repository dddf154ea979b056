"""`balloon eval`: exit codes, the summary, --json, --csv, and the exact error lines."""

from __future__ import annotations

import csv
import io
import json

import cv2
import numpy as np
import pytest

from balloon_cli import profile as profiles

from ..pipeline.synth import disc_profile, write_clip


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "profiles").mkdir()
    profiles.dump(disc_profile(), tmp_path / "profiles" / "disc.toml")
    profiles.dump(profiles.Profile.new("bare"), tmp_path / "profiles" / "bare.toml")


@pytest.fixture
def clip(tmp_path):
    return write_clip(tmp_path / "disc.mp4", 10)


def test_eval_summary(cli, clip):
    r = cli("eval", clip, "--profile", "disc")
    assert r.exit_code == 0, r.stderr
    assert "balloon eval (profile disc)" in r.stdout and "disc.mp4" in r.stdout
    for row in ("frames", "detected", "tracking", "lock switches", "jitter (median / p95)",
                "speed"):
        assert row in r.stdout
    assert "10  at 240x160" in r.stdout and "(steps > 40 px)" in r.stdout
    assert r.stderr == ""


def test_eval_json_and_csv(cli, clip, tmp_path):
    r = cli("eval", clip, "--profile", "profiles/disc.toml", "--json", "--csv", "f.csv",
            "--stride", "2", "--end", "9")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["frames"] == 5 and data["frames_detected"] == 5 and data["lock_switches"] == 0
    assert data["csv"] == "f.csv" and data["resized"] is False and data["legacy"] is False
    from balloon_cli._native import enabled

    assert data["compiled"] is enabled()  # the kernels are built in every test run
    with open(tmp_path / "f.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [row["frame"] for row in rows] == ["0", "2", "4", "6", "8"]


def test_eval_annotated_output(cli, clip, tmp_path):
    r = cli("eval", clip, "--profile", "disc", "--out", "ann.mp4")
    assert r.exit_code == 0, r.stderr
    assert "annotated video" in r.stdout
    cap = cv2.VideoCapture(str(tmp_path / "ann.mp4"))
    assert cap.read()[0]
    cap.release()


def test_eval_progress_bar_on_a_terminal(cli, clip, monkeypatch):
    from rich.console import Console

    from balloon_cli.cli import console

    import balloon_cli.scoring.eval as cmd  # the command imports evaluate() from here when it runs

    calls = []
    real = cmd.evaluate

    def spy(*args, progress=None, **kwargs):
        def wrapped(done, total):
            calls.append((done, total))
            progress(done, total)
        return real(*args, progress=wrapped, **kwargs)

    monkeypatch.setattr(cmd, "evaluate", spy)
    monkeypatch.setattr(console, "err", Console(file=io.StringIO(), force_terminal=True,
                                                 width=80))
    r = cli("eval", clip, "--profile", "disc")
    assert r.exit_code == 0, r.stderr
    assert calls[-1] == (10, 10)


def _error_line(r):
    assert r.exit_code == 1
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_missing_video(cli):
    r = cli("eval", "nope.mp4", "--profile", "disc")
    assert _error_line(r) == "balloon: error: nope.mp4: no such file or directory"


def test_empty_video(cli, tmp_path):
    (tmp_path / "empty.mp4").write_bytes(b"")
    r = cli("eval", "empty.mp4", "--profile", "disc")
    assert _error_line(r) == "balloon: error: video empty.mp4 is empty (0 bytes)"


def test_unreadable_video(cli, tmp_path):
    (tmp_path / "junk.mp4").write_bytes(b"hello world" * 100)
    r = cli("eval", "junk.mp4", "--profile", "disc")
    assert _error_line(r) == ("balloon: error: cannot read video junk.mp4: OpenCV cannot "
                              "decode it (convert it with: ffmpeg -i IN -c:v libx264 OUT.mp4)")


def test_empty_image_directory(cli, tmp_path):
    (tmp_path / "frames").mkdir()
    r = cli("eval", "frames", "--profile", "disc")
    line = _error_line(r)
    assert line.startswith("balloon: error: directory frames holds no images (.bmp, .jpeg,")


def test_missing_profile(cli, clip):
    r = cli("eval", clip, "--profile", "missing.toml")
    assert _error_line(r) == ("balloon: error: profile missing.toml not found "
                              "(create one with: balloon fit SAMPLES.csv -o NAME)")


def test_profile_without_colour(cli, clip):
    r = cli("eval", clip, "--profile", "bare")
    assert _error_line(r) == ("balloon: error: profile 'bare' has no [colour] model "
                              "(run: balloon fit SAMPLES.csv -o bare)")


def test_frame_too_small_for_the_grid(cli, tmp_path):
    cv2.imwrite(str(tmp_path / "tiny.png"), np.zeros((6, 40, 3), np.uint8))
    r = cli("eval", "tiny.png", "--profile", "disc")
    assert _error_line(r) == ("balloon: error: frame is 40x6 pixels: the 12x18 grid cannot "
                              "divide it (a cell needs at least one pixel)")


def test_bad_stride(cli, clip):
    r = cli("eval", clip, "--profile", "disc", "--stride", "0")   # a bad option value: exit 2
    assert r.exit_code == 2 and "Invalid value for '--stride'" in r.stderr


def test_eval_scores_labelled_stills_per_scene(cli, stills, tmp_path):
    frames, boxes = stills
    lines = boxes.read_text().splitlines()
    # image_0001..0006 as frames 1-3 and 40-42: two scenes by the frame-number gap
    renamed = tmp_path / "two"
    renamed.mkdir()
    rows = [lines[0]]
    for k, line in enumerate(lines[1:]):
        n = k + 1 if k < 3 else 37 + k
        (renamed / f"image_{n:04d}.png").write_bytes((frames / f"image_{k + 1:04d}.png")
                                                     .read_bytes())
        rows.append(line.replace(f"image_{k + 1:04d}.png", f"image_{n:04d}.png"))
    truth = tmp_path / "two.csv"
    truth.write_text("\n".join(rows) + "\n")
    good = profiles.Profile.new("good").with_colour(
        profiles.Colour(mean=(-70.0, 49.0), covariance=((30.0, 0.0), (0.0, 30.0))))
    profiles.dump(good, tmp_path / "good.toml")
    r = cli("eval", renamed, "--profile", tmp_path / "good.toml", "--truth", truth, "--json")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["in_sample"] is False and "warning" not in r.stderr   # fitted elsewhere
    assert [s["scene"] for s in got["scenes"]] == ["0001-0003", "0040-0042"]
    assert got["pooled"] == {"frames": 6, "targets": 6, "hits": 6, "false_locks": 0,
                             "misses": 0, "hit_rate": 1.0}
    r = cli("eval", renamed, "--profile", tmp_path / "good.toml", "--truth", truth)
    assert r.exit_code == 0 and "all scenes" in r.stdout and "hit rate 100.0%" in r.stdout
    r = cli("eval", renamed, "--profile", tmp_path / "good.toml", "--truth", truth, "--scene-gap",
            "100", "--json")
    assert [s["scene"] for s in json.loads(r.stdout)["scenes"]] == ["0001-0042"]
    r = cli("eval", renamed, "--profile", tmp_path / "good.toml", "--truth", truth, "--out",
            tmp_path / "a.mp4")
    assert r.exit_code == 2 and "--out does not apply to still frames" in r.stderr


def test_eval_of_stills_says_when_the_profile_was_fitted_on_them(cli, stills, tmp_path,
                                                                  monkeypatch):
    """A profile fitted from these very boxes: the scores are in-sample, and eval says so
    (and where the honest number comes from)."""
    monkeypatch.chdir(tmp_path)
    frames, boxes = stills
    assert cli("fit", "--frames", frames, "--boxes", boxes, "-o", "made").exit_code == 0
    r = cli("eval", frames, "--profile", "made", "--truth", boxes, "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["in_sample"] is True
    assert "colour model was fitted from" in r.stderr and "--check-scenes" in r.stderr
    # the same boxes under another name are the same boxes (the file's sha256 counts)
    copy = tmp_path / "copy.csv"
    copy.write_bytes(boxes.read_bytes())
    r = cli("eval", frames, "--profile", "made", "--truth", copy, "--json")
    assert json.loads(r.stdout)["in_sample"] is True
