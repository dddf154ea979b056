"""Every option of every command, given a bad value: exit 2 (a bad option value) or 1 (a file
that cannot be used), one line naming the problem, never a traceback.

The options are found by walking the CLI itself, so a new option is swept too: numbers get
a word and an out-of-range value, closed sets an unknown word, file options a directory
(where a file is written or read) and a missing file.
"""

from __future__ import annotations

import typing

import pytest
import typer

from balloon_cli.cli import app


def _commands():
    root = typer.main.get_command(app)
    out = []
    for name, cmd in sorted(root.commands.items()):
        subs = getattr(cmd, "commands", None)
        if subs:
            out += [(f"{name} {sub}", c) for sub, c in sorted(subs.items())]
        else:
            out.append((name, cmd))
    return out


def _options(cmd):
    """(option, annotation, min, max) of the command's valued options: Typer >= 0.29 keeps
    the annotation, older ones a click type (INT, FLOAT, IntRange, FloatRange, Choice)."""
    for p in cmd.params:
        if type(p).__name__ != "TyperOption" or p.is_flag or p.count:
            continue
        described = getattr(p, "type_descriptor", None)
        if described is not None:
            yield p.opts[0], described.annotation, p.min, p.max
            continue
        kind = type(p.type).__name__
        lo, hi = getattr(p.type, "min", None), getattr(p.type, "max", None)
        if kind in ("IntParamType", "IntRange"):
            yield p.opts[0], int, lo, hi
        elif kind in ("FloatParamType", "FloatRange"):
            yield p.opts[0], float, lo, hi
        elif kind == "Choice":
            yield p.opts[0], typing.Literal["choice"], None, None


def _bad_values(annotation, lo, hi):
    if annotation in (int, float):
        yield "x"
        if lo is not None:
            yield str(lo - 1)
        if hi is not None:
            yield str(hi + 1)
    if typing.get_origin(annotation) is typing.Literal:
        yield "bogus"


CASES = [(name, option, value) for name, cmd in _commands()
         for option, annotation, lo, hi in _options(cmd)
         for value in _bad_values(annotation, lo, hi)]


def _no_traceback(r):
    assert r.exception is None, repr(r.exception)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout


def test_the_sweep_covers_every_command():
    swept = {name.split()[0] for name, _, _ in CASES}
    assert {"eval", "fit", "sample", "record", "tune", "synth", "monitor", "sim",
            "emulate"} <= swept
    assert len(CASES) > 60


@pytest.mark.parametrize("command, option, value", CASES,
                         ids=[f"{c}{o}={v}" for c, o, v in CASES])
def test_a_bad_option_value_exits_2_naming_the_option(cli, tmp_path, monkeypatch, command,
                                                      option, value):
    monkeypatch.chdir(tmp_path)
    r = cli(*command.split(), option, value)
    _no_traceback(r)
    assert r.exit_code == 2, (r.exit_code, r.stderr)
    assert f"Invalid value for '{option}'" in r.stderr or option in r.stderr, r.stderr


#: (command line, the file option): a directory where a file goes must be refused cleanly.
FILE_CASES = [
    (["eval", "{clip}", "--profile", "green-samples", "--csv", "{dir}"], "--csv"),
    (["eval", "{clip}", "--profile", "green-samples", "--out", "{dir}"], "--out"),
    (["eval", "{dir}", "--profile", "green-samples"], "VIDEO"),
    (["eval", "{clip}", "--profile", "{dir}"], "--profile"),
    (["eval", "{clip}", "--profile", "green-samples", "--truth", "{dir}"], "--truth"),
    (["eval", "{clip}", "--profile", "green-samples", "--truth", "{missing}"], "--truth"),
    (["fit", "{dir}"], "FILES"),
    (["fit", "{missing}"], "FILES"),
    (["fit", "{samples}", "--plot", "{dir}"], "--plot"),
    (["fit", "{samples}", "-o", "{dir}/"], "-o"),
    (["synth", "-o", "{tmp}/c.mp4", "--truth", "{dir}"], "--truth"),
    (["sample", "--side", "center", "--port", "emu://nicla", "-o", "{dir}", "--force"], "-o"),
    (["profile", "show", "{dir}"], "NAME"),
    (["profile", "set", "{missing}", "detector.decay=0.5"], "NAME"),
    (["profile", "import", "{dir}"], "SCRIPT"),
    (["flash", "--profile", "green-samples", "-o", "{dir}"], "-o"),
    (["sim", "{dir}", "{clip}"], "SCRIPT"),
    (["tune", "{clip}", "--truth", "{dir}", "--profile", "green-samples"], "--truth"),
    (["monitor", "--uart", "{missing}"], "--uart"),
]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    from balloon_cli.synth import get_scene, write_clip

    path = tmp_path_factory.mktemp("sweep") / "clip.mp4"
    write_clip(path, None, get_scene("clean"), 4)
    return path


@pytest.mark.parametrize("args, option", FILE_CASES, ids=[" ".join(a) for a, _ in FILE_CASES])
def test_a_file_option_given_a_directory_or_nothing_fails_in_one_line(cli, tmp_path, clip,
                                                                     args, option):
    (tmp_path / "a_dir").mkdir()
    samples = tmp_path / "s.csv"
    samples.write_text("a,b\n" + "".join(f"{-20 + i % 7},{15 + i % 5}\n" for i in range(300)))
    subs = {"clip": str(clip), "dir": str(tmp_path / "a_dir"), "tmp": str(tmp_path),
            "missing": str(tmp_path / "nothing_here.csv"), "samples": str(samples)}
    r = cli(*[a.format(**subs) for a in args])
    _no_traceback(r)
    assert r.exit_code in (1, 2), (r.exit_code, r.stdout, r.stderr)
    errors = [x for x in r.stderr.splitlines()
              if x.startswith("balloon: error:") or x.startswith("Error:")]
    assert len(errors) == 1, r.stderr
