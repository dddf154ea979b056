"""CLI conventions: closed sets are choices (shown in the help; a bad value is a usage
error, exit 2, naming the option), commands in workflow order, shell completion, and
--json on stdout."""

from __future__ import annotations

import json

import pytest

from balloon_cli.cli.app import WORKFLOW


@pytest.mark.parametrize("args, option, choices", [
    (["sample", "--side", "middle"], "--side", "'left', 'center', 'right'"),
    (["fit", "x.csv", "--model", "svm"], "--model", "'gaussian', 'mixture'"),
    (["tune", "d", "--truth", "t.csv", "--profile", "p", "--objective", "f1"], "--objective",
     "'hits-2fl', 'auc'"),
    (["tune", "d", "--truth", "t.csv", "--profile", "p", "--split", "random"], "--split",
     "'scene', 'interleaved'"),
    (["eval", "v.mp4", "--profile", "p", "--compare", "v2"], "--compare", "'legacy'"),
    (["synth", "-o", "c.mp4", "--colour", "pink"], "--colour",
     "'green', 'purple', 'red', 'blue'"),
    (["synth", "-o", "c.mp4", "--background", "moon"], "--background",
     "'arena', 'white-wall', 'plain'"),
])
def test_a_bad_choice_exits_2_naming_the_option_and_the_choices(cli, args, option, choices):
    r = cli(*args)
    assert r.exit_code == 2
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"Error: Invalid value for '{option}'") and choices in last
    help_text = cli(args[0], "--help").stdout
    assert f"<{choices.replace(chr(39), '').replace(', ', '|')}>" in help_text


@pytest.mark.parametrize("args", [
    ["sample", "--frames", "-1"], ["eval", "v.mp4", "--profile", "p", "--stride", "x"],
    ["tune", "d", "--truth", "t", "--profile", "p", "--trials", "-2"],
    ["fit", "x.csv", "--components", "9"], ["synth", "-o", "c.mp4", "--frames", "0"],
])
def test_bad_numbers_exit_2(cli, args):
    assert cli(*args).exit_code == 2


def test_commands_are_listed_in_workflow_order_with_completion(cli):
    out = cli("--help").stdout
    listed = [line.split()[0] for line in out.split("Commands:", 1)[1].splitlines()
              if line.startswith("  ") and line.split()]
    assert listed == [c for c in WORKFLOW if c in listed]
    assert listed[:5] == ["gains", "sample", "fit", "flash", "eval"]
    assert "--install-completion" in out


def test_sim_json_is_the_only_thing_on_stdout(cli, tmp_path):
    from balloon_cli.synth import get_scene, write_clip

    clip = tmp_path / "c.mp4"
    write_clip(clip, None, get_scene("clean"), 5)
    script = tmp_path / "s.py"
    script.write_text("import sensor\nsensor.reset()\nsensor.set_pixformat(sensor.RGB565)\n"
                      "sensor.set_framesize(sensor.QQVGA)\nfor i in range(3):\n"
                      "    sensor.snapshot()\n    print('line', i)\n", encoding="utf-8")
    r = cli("sim", script, clip, "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert [x["text"] for x in data["lines"]] == ["line 0", "line 1", "line 2"]


@pytest.mark.parametrize("args", [["--stride", "0"], ["--start", "-5"], ["--start", "5",
                                                                         "--end", "2"]])
def test_eval_frame_selection_errors_are_usage_errors(cli, tmp_path, args):
    r = cli("eval", tmp_path / "v.mp4", "--profile", "green-samples", *args)
    assert r.exit_code == 2 and "Invalid value for" in r.stderr


def test_fit_refuses_values_that_are_not_ab_samples(cli, tmp_path):
    bad = tmp_path / "huge.csv"
    bad.write_text("a,b\n1e308,1\n-1e308,2\n3,4\n")
    r = cli("fit", bad, "-o", tmp_path / "p.toml")
    assert r.exit_code == 1 and not (tmp_path / "p.toml").exists()
    assert r.stderr.strip() == ("balloon: error: a sample value is 1e+308: LAB A/B values lie "
                                "within -256..256 (the camera's are -128..127) (these are not "
                                "A/B samples; check the file's columns)")
    assert "RuntimeWarning" not in r.stderr


def test_a_huge_profile_name_is_refused():
    from balloon_cli import profile as P
    from balloon_cli.errors import ProfileError

    with pytest.raises(ProfileError, match="must be at most 64 characters"):
        P.Profile.new("x" * 100_000)
    assert P.Profile.new("x" * 64).name == "x" * 64


def test_verbose_says_where_values_came_from(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("-v", "flash", "--profile", "green", "--dry-run")
    assert r.exit_code == 0, r.stderr
    assert "balloon: profile 'green' is the example shipped with balloon" in r.stderr
    quiet = cli("flash", "--profile", "green", "--dry-run")
    assert quiet.exit_code == 0 and "balloon: profile" not in quiet.stderr
    # eval checks its outputs against the profile file, then runs it: said once
    clip = tmp_path / "two.mp4"
    assert cli("synth", "-o", clip, "--frames", "2").exit_code == 0
    r = cli("-v", "eval", clip, "--profile", "green", "--json")
    assert r.exit_code == 0, r.stderr
    assert r.stderr.count("balloon: profile 'green' is") == 1
    r = cli("-v", "monitor", "--port", "emu://nicla", "--frames", "1", "--duration", "0.5")
    assert "balloon: port emu://nicla (from --port)" in r.stderr
