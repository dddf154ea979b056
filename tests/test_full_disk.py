"""A full disk at the moment an output is committed: every command that writes ends with one
line and exit 1, the file it would have replaced is untouched and no temporary file is left.

The disk is "full" when the written file is flushed to it (``os.fsync`` raises ENOSPC), the
last step before the rename that publishes it. (sample and record, which stream to disk as
they go, have their own tests: tests/firmware/test_sample.py, test_record_faults.py.)
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MARK = "the file that was here before\n"


@pytest.fixture
def full_disk(monkeypatch):
    """From now on, flushing a written file to disk fails as on a full disk."""

    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    def arm():
        monkeypatch.setattr(os, "fsync", no_space)
    return arm


def _one_error_line(r, path: Path) -> None:
    lines = [x for x in r.stderr.splitlines() if x.strip()
             and not x.startswith("balloon: warning:")]
    assert r.exit_code == 1, r.stderr
    assert len(lines) == 1 and lines[0].startswith("balloon: error: cannot write") \
        and "No space left on device" in lines[0], r.stderr
    assert not [p for p in path.parent.iterdir() if p.name.startswith(f".{path.name}.")]


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "profiles").mkdir()
    for name in ("green", "green-samples"):
        shutil.copy(REPO / "profiles" / f"{name}.toml", tmp_path / "profiles" / f"{name}.toml")
    return tmp_path


@pytest.fixture
def clip(work, cli):
    r = cli("synth", "-o", work / "clip.mp4", "--truth", work / "clip.csv", "--frames", "8")
    assert r.exit_code == 0, r.stderr
    return work / "clip.mp4"


def test_eval_csv(cli, work, clip, full_disk):
    out = work / "rows.csv"
    out.write_text(MARK)
    full_disk()
    r = cli("eval", clip, "--profile", "green-samples", "--csv", out, "--force")
    _one_error_line(r, out)
    assert out.read_text() == MARK


def _hidden(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("fault", ["fsync", "unfinished"])
def test_eval_out_and_synth_videos(cli, work, clip, full_disk, monkeypatch, fault):
    """The annotated video of eval --out and synth's mp4: OpenCV's writer cannot report a
    failed write, so the file is checked (it plays with every frame written) and flushed
    before it replaces anything. A failure of either is one line, the old file stays."""
    import balloon_cli.video

    ann, made = work / "ann.mp4", work / "made.mp4"
    ann.write_text(MARK)
    made.write_text(MARK)
    if fault == "fsync":
        full_disk()
        said = "No space left on device"
    else:   # what a full disk leaves: an mp4 without its index, which does not play
        monkeypatch.setattr(balloon_cli.video, "video_frame_count", lambda path: 0)
        said = "the video encoder could not finish it (a full disk?)"
    for r, path in ((cli("eval", clip, "--profile", "green-samples", "--out", ann, "--force"),
                     ann),
                    (cli("synth", "-o", made, "--frames", "4", "--force"), made)):
        lines = [x for x in r.stderr.splitlines() if x.strip()]
        assert r.exit_code == 1, r.stderr
        assert len(lines) == 1 and lines[0].startswith(f"balloon: error: cannot write {path}")
        assert said in lines[0], lines[0]
        assert path.read_text() == MARK
    assert _hidden(work) == []


def test_fit_into_a_profile(cli, work, full_disk):
    samples = work / "s.csv"
    samples.write_text("a,b\n" + "".join(f"{-20 + i % 7},{15 + i % 5}\n" for i in range(300)))
    profile = work / "profiles" / "green.toml"
    before = profile.read_text()
    full_disk()
    r = cli("fit", samples, "-o", profile)
    _one_error_line(r, profile)
    assert profile.read_text() == before


def test_profile_set_and_import(cli, work, full_disk):
    profile = work / "profiles" / "green.toml"
    before = profile.read_text()
    script = work / "detection.py"
    script.write_text('SENSITIVITY = 2.7\n\ndef run_detection():\n'
                      '    GAUSSIAN_INFO = "[1.0, 2.0] , [[0.05, 0.0], [0.0, 0.05]]"\n')
    target = work / "profiles" / "imported.toml"
    target.write_text(MARK)
    full_disk()
    _one_error_line(cli("profile", "set", profile, "detector.sensitivity=2.2"), profile)
    assert profile.read_text() == before
    _one_error_line(cli("profile", "import", script, "-o", target, "--force"), target)
    assert target.read_text() == MARK


def test_synth_truth(cli, work, full_disk):
    truth = work / "t.csv"
    truth.write_text(MARK)
    full_disk()
    r = cli("synth", "-o", work / "t.mp4", "--truth", truth, "--frames", "4", "--force")
    _one_error_line(r, truth)
    assert truth.read_text() == MARK


def test_flash_to_a_file(cli, work, full_disk):
    out = work / "main.py"
    out.write_text(MARK)
    full_disk()
    _one_error_line(cli("flash", "--profile", "green", "-o", out), out)
    assert out.read_text() == MARK


def test_gains_into_a_profile(cli, work, full_disk):
    profile = work / "profiles" / "green.toml"
    before = profile.read_text()
    full_disk()
    r = cli("gains", "--profile", profile, "--port", "emu://nicla", "--settle", "0.1",
            "--lock", "0.1")
    _one_error_line(r, profile)
    assert profile.read_text() == before
