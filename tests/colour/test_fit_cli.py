from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from balloon_cli import profile as P
from balloon_cli.colour.samples import write_csv


@pytest.fixture
def samples_csv(tmp_path: Path) -> Path:
    rng = np.random.default_rng(5)
    ab = rng.multivariate_normal([-23, 15], [[34, -32], [-32, 55]], size=2000).round()
    path = tmp_path / "green.csv"
    write_csv(path, ab)
    return path


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def test_fit_creates_profile_named_after_the_file(cli, samples_csv: Path, tmp_path: Path):
    r = cli("fit", samples_csv)
    assert r.exit_code == 0, r.stderr
    path = tmp_path / "profiles" / "green.toml"
    p = P.load(path)
    assert p.name == "green" and p.colour.n_samples == 2000
    assert p.colour.sources[0].file == "green.csv"
    assert "colour model →" in r.stdout and "(created)" in r.stdout
    assert "mean (a, b)" in r.stdout and "pass threshold" in r.stdout


def test_fit_json_report(cli, samples_csv: Path):
    r = cli("fit", samples_csv, "-o", "x.toml", "--name", "mine", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["profile"] == "x.toml" and data["name"] == "mine" and data["created"] is True
    p = P.load("x.toml")
    assert data["mean"] == list(p.colour.mean)
    assert data["precision"] == [list(row) for row in p.colour.precision]
    assert 0.8 < data["pass_share"] <= 1.0
    assert data["sigma_major"] > data["sigma_minor"] > 0


def test_fit_into_existing_profile_replaces_colour_only(cli, samples_csv: Path):
    base = P.Profile.new("arena").with_gains(P.Gains(1250, 85, 1, 2, 84, 64, 88, 72, 56, 56, 40,
                                                     0))
    text = P.dumps(base).replace("sensitivity = 2.7", "sensitivity = 2.1  # arena lights")
    Path("arena.toml").write_text(text)
    r = cli("fit", samples_csv, "-o", "arena.toml", "--epsilon", "0.5")
    assert r.exit_code == 0, r.stderr
    assert "(updated [colour])" in r.stdout
    updated = Path("arena.toml").read_text()
    assert "sensitivity = 2.1  # arena lights" in updated
    p = P.load("arena.toml")
    assert p.name == "arena" and p.camera.gains == base.camera.gains
    assert p.colour.epsilon == 0.5 and p.detector.sensitivity == 2.1


def test_fit_plot_writes_a_png(cli, samples_csv: Path):
    r = cli("fit", samples_csv, "--plot", "fit.png", "--robust")
    assert r.exit_code == 0, r.stderr
    assert Path("fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fit_reports_skipped_lines_as_a_warning(cli, tmp_path: Path):
    path = tmp_path / "s.csv"
    path.write_text("a,b\n1,2\nbroken\n3,5\n4,4\n")
    r = cli("fit", path, "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["lines_skipped"] == 1
    r = cli("fit", path)
    assert "balloon: warning: skipped 1 unreadable line (first: s.csv:3)" in r.stderr


@pytest.mark.parametrize(
    ("content", "error"),
    [
        ("", "balloon: error: {p}: the file is empty (record samples with: balloon sample -o "
             "FILE.csv)"),
        ("a,b\n1,2\n3,4\n", "balloon: error: need at least 3 samples to fit a colour model, "
                            "got 2 (sample more frames with balloon sample)"),
        ("a,b\n1,2\n1,2\n1,2\n", "balloon: error: the 3 samples are identical: their covariance "
                                 "is singular (pass --epsilon 0.2 (or larger) to fit an "
                                 "epsilon-wide model anyway)"),
        ("a,b\n1,1\n2,2\n3,3\n", "balloon: error: the 3 samples are collinear: their covariance "
                                 "is singular (pass --epsilon 0.2 (or larger) to fit an "
                                 "epsilon-wide model anyway)"),
        ("a,b\n1,2\ninf,3\n4,4\n", "balloon: error: {p}:3: a = inf is not a finite number "
                                   "(remove the line or re-sample)"),
    ],
)
def test_bad_input_exits_1_with_one_line_and_writes_nothing(cli, tmp_path: Path, content, error):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    existing = tmp_path / "keep.toml"
    P.dump(P.Profile.new("keep"), existing)
    before = existing.read_bytes()
    for target in ("keep.toml", "new.toml"):
        r = cli("fit", path, "-o", target, "--plot", "p.png")
        assert r.exit_code == 1
        assert r.stderr.splitlines() == [error.format(p=path)]
        assert r.stdout == ""
    assert existing.read_bytes() == before
    assert not Path("new.toml").exists() and not Path("p.png").exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.csv", "keep.toml"]


def test_identical_samples_fit_with_explicit_epsilon(cli, tmp_path: Path):
    path = tmp_path / "same.csv"
    path.write_text("a,b\n1,2\n1,2\n1,2\n")
    assert cli("fit", path, "--epsilon", "0.2", "--json").exit_code == 0


def test_invalid_existing_profile_is_reported_not_overwritten(cli, samples_csv: Path):
    Path("broken.toml").write_text("[profile]\nname = 'x'\n[detector]\ndecay = 3\n")
    r = cli("fit", samples_csv, "-o", "broken.toml")
    assert r.exit_code == 1
    assert r.stderr.strip() == ("balloon: error: broken.toml: detector.decay = 3 is invalid: "
                                "must be a number in [0, 1]")
    assert Path("broken.toml").read_text() == "[profile]\nname = 'x'\n[detector]\ndecay = 3\n"


def test_missing_file_and_usage_errors(cli):
    r = cli("fit", "nope.csv")
    assert (r.exit_code, r.stderr.strip()) == (1, "balloon: error: sample file nope.csv not found")
    r = cli("fit")
    assert r.exit_code == 2
    assert "Invalid value for 'FILES...': give sample files, or --frames DIR --boxes FILE" in \
        r.stderr
    r = cli("fit", "x.csv", "--epsilon", "lots")
    assert r.exit_code == 2 and "Invalid value for '--epsilon'" in r.stderr


def test_ctrl_c_exits_130(cli, samples_csv: Path, monkeypatch):
    import balloon_cli.colour.fit as fit_core   # the CLI imports it when a fit runs

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(fit_core, "fit_files", interrupted)
    r = cli("fit", samples_csv)
    assert (r.exit_code, r.stderr.strip()) == (130, "balloon: error: interrupted")


def test_profile_show_and_list(cli, samples_csv: Path):
    assert cli("fit", samples_csv).exit_code == 0
    r = cli("profile", "show", "green", "--json")
    assert r.exit_code == 0
    data = json.loads(r.stdout)
    assert data["path"].endswith("profiles/green.toml") and data["colour"]["n_samples"] == 2000
    r = cli("profile", "list")
    assert r.exit_code == 0 and "green" in r.stdout
    r = cli("profile", "show", "nosuch")
    assert r.exit_code == 1 and r.stderr.startswith("balloon: error: profile 'nosuch' not found")


def test_console_script_and_module_entry_points(samples_csv: Path):
    for cmd in ([sys.executable, "-m", "balloon_cli", "--version"],
                [str(Path(sys.executable).parent / "balloon"), "--version"]):
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        assert out.stdout.startswith("balloon ")
    out = subprocess.run([sys.executable, "-m", "balloon_cli", "fit", "missing.csv"],
                         capture_output=True, text=True)
    assert (out.returncode, out.stderr) == (1, "balloon: error: sample file missing.csv not "
                                               "found\n")
    out = subprocess.run([sys.executable, "-m", "balloon_cli", "nosuchcommand"],
                         capture_output=True, text=True)
    assert out.returncode == 2


def test_fit_target_adds_and_replaces_one_target(cli, samples_csv: Path, tmp_path: Path):
    rng = np.random.default_rng(6)
    purple = tmp_path / "purple.csv"
    write_csv(purple, rng.multivariate_normal([30, -40], [[20, 5], [5, 25]], size=800).round())
    assert cli("fit", samples_csv, "-o", "both").exit_code == 0
    r = cli("fit", purple, "-o", "both", "--target", "purple", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["target"] == "purple" and data["targets"] == ["both", "purple"]
    p = P.load(tmp_path / "profiles" / "both.toml")
    assert p.target_names == ("both", "purple") and p.active_name == "both"
    assert p.require_colour("purple").n_samples == 800
    green_before = p.require_colour("both")
    # fitting purple again replaces that target only; without --target the active one
    assert cli("fit", purple, "-o", "both", "--target", "purple", "--epsilon", "1").exit_code == 0
    p = P.load(tmp_path / "profiles" / "both.toml")
    assert p.require_colour("purple").epsilon == 1 and p.require_colour("both") == green_before
    text = (tmp_path / "profiles" / "both.toml").read_text()
    assert "[colour.targets.purple]" in text and 'active = "both"' in text
    r = cli("fit", samples_csv, "-o", "both", "--target", "no good")
    assert r.exit_code == 1 and "a target name is" in r.stderr
