"""Bad arguments to the device commands end in one line, never a traceback (issue 14,
item 7): a video the emulator cannot read, --flash on a file, -o on a directory, and emu://
option values out of range."""

from __future__ import annotations

import pytest


def _one_line(r):
    lines = [x for x in r.stderr.strip().splitlines() if x.strip()]
    assert r.exception is None, repr(r.exception)
    assert len(lines) == 1 and lines[0].startswith("balloon: error: "), lines
    return lines[0]


def test_emulate_refuses_what_it_cannot_use(cli, tmp_path):
    text = tmp_path / "text.mp4"
    text.write_text("hello")
    empty = tmp_path / "zero.mp4"
    empty.write_bytes(b"")
    assert "OpenCV cannot decode it" in _one_line(cli("emulate", "--video", text))
    assert "is empty (0 bytes)" in _one_line(cli("emulate", "--video", empty))
    r = cli("emulate", "--flash", text)
    assert r.exit_code == 1 and "is a file, not a directory" in _one_line(r)


def test_sample_refuses_a_directory_and_contradicting_flags(cli, tmp_path):
    r = cli("sample", "--side", "center", "--port", "emu://nicla", "--frames", "2", "-o",
            tmp_path, "--force")
    assert r.exit_code == 1 and "is a directory" in _one_line(r)
    r = cli("sample", "--side", "center", "--port", "emu://nicla", "--frames", "2", "-o",
            tmp_path / "s.csv", "--append", "--force")
    assert r.exit_code == 1 and "--append and --force" in _one_line(r)
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.parametrize("option", ["fps=-5", "fps=nan", "fps=inf", "fps=0", "drop=2",
                                    "corrupt=-0.1", "garbage=nan"])
def test_emu_options_out_of_range(cli, tmp_path, option):
    r = cli("sample", "--side", "center", "--port", f"emu://nicla?{option}", "--frames", "2",
            "-o", tmp_path / "s.csv")
    key, value = option.split("=")
    assert r.exit_code == 1
    assert f"bad value '{value}' for option '{key}'" in _one_line(r)
