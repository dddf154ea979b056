"""Partial results are never silent (issue 14, item 6): a clip that ends before the frames
its container declares, and truth frames that were not scored, are reported and warned."""

from __future__ import annotations

import json

import cv2
import numpy as np


def _truncated_avi(tmp_path):
    path = tmp_path / "cut.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (320, 240))
    for i in range(150):
        f = np.full((240, 320, 3), 110, np.uint8)
        cv2.circle(f, (50 + i, 120), 30, (60, 170, 40), -1)
        writer.write(f)
    writer.release()
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])        # the index says 150 frames
    truth = tmp_path / "cut.csv"
    truth.write_text("frame,x,y,w,h\n" + "".join(f"{i},{20 + i},90,60,60\n" for i in range(150)))
    return path, truth


def test_a_truncated_clip_and_its_unscored_truth_frames_are_reported(cli, tmp_path):
    clip, truth = _truncated_avi(tmp_path)
    r = cli("eval", clip, "--profile", "green-samples", "--truth", truth, "--json")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    decoded = got["frames"]
    assert 0 < decoded < 150 and got["frames_declared"] == 150
    assert got["truth"]["frames_unscored"] == 150 - decoded
    warnings = [x for x in r.stderr.splitlines() if x.startswith("balloon: warning: ")]
    assert any(f"{decoded} frames decoded of the 150 its container declares" in w
               for w in warnings)
    assert any(f"{150 - decoded} labelled frames of" in w and "not scored" in w
               for w in warnings)


def test_a_whole_clip_gives_no_such_warning(cli, tmp_path):
    from balloon_cli.synth import get_scene, write_clip

    clip = tmp_path / "c.mp4"
    write_clip(clip, tmp_path / "c.csv", get_scene("clean"), 20)
    r = cli("eval", clip, "--profile", "green-samples", "--truth", tmp_path / "c.csv", "--json")
    got = json.loads(r.stdout)
    assert r.exit_code == 0 and got["frames"] == 20 == got["frames_declared"]
    assert got["truth"]["frames_unscored"] == 0 and "warning" not in r.stderr
