"""`balloon eval --truth`: scores in the table and JSON, --fail-under, --compare, --plot."""

from __future__ import annotations

import json

import pytest

from balloon_cli import profile as profiles
from balloon_cli.scoring.eval import PLOT_FILES, evaluate

from ..pipeline.synth import RADIUS, disc_centre, disc_profile, write_clip

N = 10


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "profiles").mkdir()
    profiles.dump(disc_profile(), tmp_path / "profiles" / "disc.toml")


def _truth_rows(size_wh=(240, 160), shift=0):
    r = RADIUS * size_wh[0] // 240
    for i in range(N):
        cx, cy = disc_centre(i, size_wh)
        yield i, cx - r + shift, cy - r, 2 * r + 1, 2 * r + 1


def _truth_csv(path, size_wh=(240, 160), shift=0):
    lines = ["frame,x,y,w,h,visible"] + [f"{i},{x},{y},{w},{h},1"
                                         for i, x, y, w, h in _truth_rows(size_wh, shift)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def clip(tmp_path):
    return write_clip(tmp_path / "disc.mp4", N)


@pytest.fixture
def truth(tmp_path):
    return _truth_csv(tmp_path / "truth.csv")


def _json(r):
    assert r.exit_code == 0, r.stderr
    return json.loads(r.stdout)


def test_scores_in_the_table(cli, clip, truth):
    r = cli("eval", clip, "--profile", "disc", "--truth", truth)
    assert r.exit_code == 0, r.stderr
    for row in ("truth", "scored frames", "precision @20 px", "success AUC", "success @IoU 0.5",
                "recall (on target)", "false-lock rate", "centre error (mean / median)",
                "target switches", "re-acquire (mean frames)", "MOTA"):
        assert row in r.stdout
    assert "10  (10 visible)" in r.stdout and r.stderr == ""


def test_scores_in_json(cli, clip, truth):
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", truth, "--json"))
    s = data["scores"]
    assert data["truth"] == {"file": str(truth), "format": "csv", "target": None,
                             "frames": 10, "frames_unlabelled": 0,
                             "frames_unscored": 0}
    assert s["precision20"] == 1.0 and s["recall"] == 1.0 and s["false_lock_rate"] == 0.0
    assert s["auc"] > 0.5 and s["centre_error_mean_px"] < 5.0
    assert len(s["precision_curve"]["share"]) == 51 and len(s["success_curve"]["share"]) == 21
    assert s["mot"]["mota"] == 1.0 and "compare" not in data


def test_no_truth_keeps_the_old_json(cli, clip):
    data = _json(cli("eval", clip, "--profile", "disc", "--json"))
    assert "scores" not in data and "truth" not in data


def test_resized_input_is_scored_in_the_truth_pixels(cli, clip, truth, tmp_path):
    big = write_clip(tmp_path / "big.mp4", N, size_wh=(360, 240))
    big_truth = _truth_csv(tmp_path / "big.csv", (360, 240))
    data = _json(cli("eval", big, "--profile", "disc", "--truth", big_truth, "--json"))
    assert data["resized"] is True and data["scores"]["precision20"] == 1.0
    native = _json(cli("eval", clip, "--profile", "disc", "--truth", truth, "--json"))
    # the same motion, 1.5x the pixels: the (Kalman-lag) error scales with the frame
    ratio = data["scores"]["centre_error_mean_px"] / native["scores"]["centre_error_mean_px"]
    assert 1.2 < ratio < 1.8


def test_stride_scores_only_evaluated_frames(cli, clip, tmp_path):
    truth = _truth_csv(tmp_path / "t.csv")
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", truth, "--json",
                     "--stride", "3"))
    assert data["scores"]["frames"] == 4  # frames 0, 3, 6, 9


def test_unlabelled_frames_are_counted_not_scored(cli, clip, tmp_path):
    t = tmp_path / "few.csv"
    t.write_text("frame,x,y,w,h\n" + "".join(f"{i},{x},{y},{w},{h}\n"
                                             for i, x, y, w, h in _truth_rows() if i < 4))
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", t, "--json"))
    assert data["scores"]["frames"] == 4 and data["truth"]["frames_unlabelled"] == 6


def test_mot_truth_with_id(cli, clip, tmp_path):
    rows = []
    for i, x, y, w, h in _truth_rows():
        rows.append(f"{i + 1},1,{x},{y},{w},{h},1,1,1")
        rows.append(f"{i + 1},2,5,5,10,10,1,1,1")
    gt = tmp_path / "gt.txt"
    gt.write_text("\n".join(rows) + "\n")
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", gt, "--truth-id", "1",
                     "--json"))
    assert data["scores"]["precision20"] == 1.0 and data["truth"]["target"] == "id 1"
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", gt, "--truth-id", "2",
                     "--json"))
    assert data["scores"]["recall"] == 0.0 and data["scores"]["false_lock_rate"] == 1.0


def test_fail_under_exits_3_after_the_report(cli, clip, truth):
    auc = _json(cli("eval", clip, "--profile", "disc", "--truth", truth, "--json"))[
        "scores"]["auc"]
    r = cli("eval", clip, "--profile", "disc", "--truth", truth,
            "--fail-under", "precision20=1.5", "--fail-under", "recall=0.5",
            "--fail-under", "auc=2")
    assert r.exit_code == 3
    assert "precision @20 px" in r.stdout
    assert r.stderr.splitlines() == [
        f"balloon: error: below --fail-under: precision20 = 1 is below 1.5, auc = {auc:.4g} "
        f"is below 2"]


def test_fail_under_passes(cli, clip, truth):
    r = cli("eval", clip, "--profile", "disc", "--truth", truth, "--json",
            "--fail-under", "precision20=0.9", "--fail-under", "mota=0.9")
    assert r.exit_code == 0 and r.stderr == ""


def _usage_line(r):
    assert r.exit_code == 2
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


@pytest.mark.parametrize("args, line", [
    (["--fail-under", "iou=0.5"], ("balloon: error: --fail-under: unknown metric 'iou' "
                                  "(valid: auc, mota, precision20, recall, success50)")),
    (["--fail-under", "false_lock_rate=0.1"], ("balloon: error: --fail-under: unknown metric "
     "'false_lock_rate' (valid: auc, mota, precision20, recall, success50)")),
    (["--fail-under", "auc"], ("balloon: error: --fail-under 'auc': expected METRIC=VALUE, "
                              "e.g. precision20=0.8")),
    (["--fail-under", "auc=high"], ("balloon: error: --fail-under auc='high': the limit must "
                                   "be a number")),
    (["--margin", "-1"], "balloon: error: --margin must be >= 0 pixels, got -1"),
])
def test_usage_errors(cli, clip, truth, args, line):
    assert _usage_line(cli("eval", clip, "--profile", "disc", "--truth", truth, *args)) == line


@pytest.mark.parametrize("args, flag", [
    (["--fail-under", "auc=0.5"], "--fail-under"),
    (["--truth-id", "1"], "--truth-id"), (["--truth-label", "b"], "--truth-label"),
])
def test_options_that_need_truth(cli, clip, args, flag):
    line = _usage_line(cli("eval", clip, "--profile", "disc", *args))
    assert line == f"balloon: error: {flag} needs --truth FILE"


def test_bad_truth_file_is_one_line(cli, clip, tmp_path):
    (tmp_path / "bad.csv").write_text("frame,x,y,w,h\n0,1,2,3,4\n1,1,2,x,4\n")
    r = cli("eval", clip, "--profile", "disc", "--truth", "bad.csv")
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.splitlines() == [
        "balloon: error: bad.csv: line 3: w = 'x' is invalid: must be a number"]


def test_truth_labelling_other_frames(cli, clip, tmp_path):
    (tmp_path / "late.csv").write_text("frame,x,y,w,h\n100,1,2,3,4\n200,1,2,3,4\n")
    r = cli("eval", clip, "--profile", "disc", "--truth", "late.csv")
    assert r.exit_code == 1
    assert r.stderr.splitlines() == [
        (f"balloon: error: late.csv labels none of the evaluated frames of {clip} "
        f"(it labels frames 100..200, 0-based)")]


def test_cvat_size_must_match_the_video(cli, clip, tmp_path):
    (tmp_path / "a.xml").write_text(
        '<annotations><image id="0" name="a" width="320" height="240">'
        '<box label="b" xtl="1" ytl="1" xbr="5" ybr="5"/></image></annotations>')
    r = cli("eval", clip, "--profile", "disc", "--truth", "a.xml")
    assert r.exit_code == 1
    assert r.stderr.splitlines() == [
        f"balloon: error: a.xml: the boxes are for 320x240 images, but {clip} is 240x160"]


def test_compare_legacy(cli, clip, truth):
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", truth, "--json",
                     "--compare", "legacy"))
    legacy = data["compare"]["legacy"]
    assert data["legacy"] is False and legacy["legacy"] is True
    assert legacy["frames"] == data["frames"] == N
    assert set(legacy["scores"]) == set(data["scores"])
    r = cli("eval", clip, "--profile", "disc", "--truth", truth, "--compare", "legacy")
    assert r.exit_code == 0, r.stderr
    header = next(line for line in r.stdout.splitlines() if "default" in line)
    assert "legacy" in header


def test_compare_without_truth_and_progress_counts_both_runs(clip):
    calls = []
    report = evaluate(clip, "disc", compare_legacy=True,
                      progress=lambda done, total: calls.append((done, total)))
    assert report.compare is not None and report.compare.scores is None
    assert calls[0] == (1, 2 * N) and calls[-1] == (2 * N, 2 * N)


def test_plots(cli, clip, truth, tmp_path):
    data = _json(cli("eval", clip, "--profile", "disc", "--truth", truth, "--json",
                     "--plot", "plots", "--compare", "legacy"))
    assert data["plots"] == [f"plots/{name}" for name in PLOT_FILES]
    for name in PLOT_FILES:
        assert (tmp_path / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
