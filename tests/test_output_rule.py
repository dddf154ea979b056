"""The output rule (README, "What balloon promises"): an output that is an input is refused,
an existing output needs --force, and all outputs are checked before any work starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli import profile as profiles
from balloon_cli.errors import OutputError
from balloon_cli.fsio import check_outputs


def test_check_outputs_rules(tmp_path):
    a, b, d = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "dir"
    a.write_text("x")
    d.mkdir()
    (tmp_path / "link.csv").symlink_to(a)
    with pytest.raises(OutputError, match=r"--csv .*a.csv is an input of this command"):
        check_outputs({"--csv": a}, [a], force=True)
    with pytest.raises(OutputError, match="is an input"):   # the same file by inode
        check_outputs({"--csv": tmp_path / "link.csv"}, [a], force=True)
    with pytest.raises(OutputError, match=r"--out and --csv both name"):
        check_outputs({"--csv": b, "--out": b})
    with pytest.raises(OutputError, match=r"a.csv exists \(pass --force"):
        check_outputs({"--csv": a})
    check_outputs({"--csv": a}, force=True)
    check_outputs({"-o": a}, replaceable=("-o",))
    with pytest.raises(OutputError, match="is a directory"):
        check_outputs({"--csv": d}, force=True)
    with pytest.raises(OutputError, match="is a file, not a directory"):
        check_outputs({"--plot": a}, directories=("--plot",))
    with pytest.raises(OutputError, match="does not exist"):
        check_outputs({"--csv": tmp_path / "no" / "x.csv"})
    check_outputs({"-o": tmp_path / "no" / "x.toml"}, makes_parent=("-o",))
    check_outputs({"--csv": None, "--plot": d}, [None], directories=("--plot",))


def _clip(tmp_path: Path) -> Path:
    from balloon_cli.synth import get_scene, write_clip

    path = tmp_path / "scene.mp4"
    write_clip(path, tmp_path / "scene.csv", get_scene("clean"), 6)
    return path


def test_eval_never_overwrites_its_inputs_and_asks_before_replacing(cli, tmp_path):
    clip = _clip(tmp_path)
    size = clip.stat().st_size
    seed = tmp_path / "seed.toml"
    seed.write_bytes(profiles.resolve("green-samples").read_bytes())
    truth = tmp_path / "scene.csv"
    for args, option in ((["--out", clip], "--out"), (["--csv", seed], "--csv"),
                         (["--csv", truth, "--truth", truth], "--csv")):
        r = cli("eval", clip, "--profile", seed, *args, "--force")
        assert r.exit_code == 1 and f"balloon: error: {option} " in r.stderr
        assert "is an input of this command" in r.stderr
    assert clip.stat().st_size == size and profiles.load(seed).name == "green-samples"
    out = tmp_path / "rows.csv"
    assert cli("eval", clip, "--profile", seed, "--csv", out).exit_code == 0
    r = cli("eval", clip, "--profile", seed, "--csv", out)
    assert r.exit_code == 1 and "rows.csv exists (pass --force to replace it)" in r.stderr
    assert cli("eval", clip, "--profile", seed, "--csv", out, "--force").exit_code == 0


def test_fit_plot_cannot_replace_the_samples_and_synth_asks_before_replacing(cli, tmp_path):
    samples = tmp_path / "green.csv"
    samples.write_text("a,b\n" + "\n".join(f"{-20 + i % 7},{15 - i % 5}" for i in range(300))
                       + "\n")
    before = samples.read_text()
    r = cli("fit", samples, "-o", tmp_path / "new.toml", "--plot", samples)
    assert r.exit_code == 1 and "--plot" in r.stderr and "is an input" in r.stderr
    assert samples.read_text() == before and not (tmp_path / "new.toml").exists()
    r = cli("fit", samples, "-o", samples)
    assert r.exit_code == 1 and "-o" in r.stderr and samples.read_text() == before
    clip = _clip(tmp_path)
    r = cli("synth", "-o", clip, "--frames", "3")
    assert r.exit_code == 1 and "scene.mp4 exists (pass --force" in r.stderr
    assert cli("synth", "-o", clip, "--frames", "3", "--force").exit_code == 0
