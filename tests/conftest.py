"""Shared fixtures: where ../shared is, and a CLI runner with fixed width and no colour."""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = (REPO / ".." / "shared").resolve()
SHARED_DATA = SHARED / "data"
VECTORS = SHARED / "reference" / "vectors"
TEST_DATA = Path(__file__).resolve().parent / "data"
LINK_HEADER = REPO / "firmware_templates" / "balloon_link.h"

# Rich reads these when a console is created or prints: no colour, a fixed width.
os.environ["NO_COLOR"] = "1"
os.environ["COLUMNS"] = "120"
os.environ.pop("FORCE_COLOR", None)


def pytest_addoption(parser: pytest.Parser) -> None:
    # Here, not in tests/firmware/conftest.py: pytest only honours options from conftests it
    # loads at start-up, and `pytest tests` does not load that one early enough.
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite golden files (tests/*/golden/) from the current output")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data, or skip: a user's clone has none."""
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is not beside this checkout")
    return SHARED_DATA


@pytest.fixture(scope="session")
def vectors_dir() -> Path:
    """../shared/reference/vectors (golden vectors from the firmware's C), or skip."""
    if not VECTORS.is_dir():
        pytest.skip("../shared/reference/vectors is not beside this checkout")
    return VECTORS


@dataclass
class CliResult:
    exit_code: int
    stdout: str
    stderr: str
    exception: BaseException | None


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch):
    """Run `balloon ARGS...` in-process; returns exit code, stdout and stderr separately."""
    from typer.testing import CliRunner

    from balloon_cli.cli import app

    runner = CliRunner()

    def run(*args: str, input: str | None = None) -> CliResult:
        result = runner.invoke(app, [str(a) for a in args], input=input,
                               env={"NO_COLOR": "1", "COLUMNS": "120", "TERM": "dumb"})
        exc = result.exception
        if isinstance(exc, SystemExit):
            exc = None
        return CliResult(result.exit_code, result.stdout, result.stderr, exc)

    return run


@pytest.fixture
def stills(tmp_path: Path) -> tuple[Path, Path]:
    """Six labelled still frames (a green disc and a white patch on grey) and their boxes CSV."""
    import cv2
    import numpy as np

    frames = tmp_path / "frames"
    frames.mkdir()
    rows = ["file,label,x,y,w,h"]
    for i, (x, y) in enumerate([(80, 90), (200, 150), (150, 110), (240, 80), (100, 170),
                                (180, 60)]):
        f = np.full((240, 320, 3), (110, 110, 110), np.uint8)
        cv2.rectangle(f, (10 + 20 * i, 10), (90 + 20 * i, 60), (235, 240, 238), -1)
        cv2.circle(f, (x, y), 34, (60, 170, 40), -1)
        cv2.imwrite(str(frames / f"image_{i + 1:04d}.png"), f)
        rows.append(f"image_{i + 1:04d}.png,green,{x - 34},{y - 34},68,68")
    boxes = tmp_path / "boxes.csv"
    boxes.write_text("\n".join(rows) + "\n")
    return frames, boxes


# --- the robot link's C decoder ----------------------------------------------------------
C_PROGRAM = r"""
#include <stdio.h>
#include "balloon_link.h"

int main(void) {
    bl_decoder dec;
    bl_packet p;
    char cmd[4];
    int c, t, n;
    bl_init(&dec);
    while ((c = getchar()) != EOF) {
        if (bl_feed(&dec, (uint8_t)c, &p))
            printf("P %u %u %u %u %u %u %d %d %u %u %u %u %u\n", (unsigned)p.frame,
                   (unsigned)p.flags, (unsigned)p.tracking, (unsigned)p.has_blob,
                   (unsigned)p.target, (unsigned)p.dt_ms, (int)p.x16, (int)p.y16,
                   (unsigned)p.r16, (unsigned)p.bx, (unsigned)p.by, (unsigned)p.bw,
                   (unsigned)p.bh);
    }
    printf("S %lu %lu %lu %lu %lu %u\n", (unsigned long)dec.packets,
           (unsigned long)dec.bad_crc, (unsigned long)dec.bad_version,
           (unsigned long)dec.bad_field, (unsigned long)dec.skipped_bytes,
           (unsigned)dec.len);
    for (t = 0; t <= 9; t++) {
        n = bl_select_command((uint8_t)t, cmd);
        if (n)
            printf("C %d %d %d %d %d %d\n", t, n, cmd[0], cmd[1], cmd[2], cmd[3]);
        else
            printf("C %d 0\n", t);
    }
    printf("K %u\n", (unsigned)bl_crc16((const uint8_t *)"123456789", 9));
    return 0;
}
"""
C_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion",
           "-Wsign-conversion", "-Wshadow", "-O2"]


def compiler(*names: str) -> str:
    """The first of these compilers on PATH, or skip."""
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    pytest.skip(f"no C compiler ({' or '.join(names)}) on PATH to build balloon_link.h's test")


class CDecoder:
    """firmware_templates/balloon_link.h compiled into a program that decodes stdin."""

    program = C_PROGRAM
    header = LINK_HEADER

    def __init__(self, exe: Path) -> None:
        self.exe = exe

    @staticmethod
    def compiler(*names: str) -> str:
        return compiler(*names)

    def run(self, stream: bytes) -> tuple[list[str], list[str]]:
        """(the P and S lines: packets and counters; the C and K lines: commands, CRC)."""
        out = subprocess.run([str(self.exe)], input=stream, capture_output=True, check=True,
                             timeout=60).stdout.decode().splitlines()
        return [x for x in out if x[0] in "PS"], [x for x in out if x[0] in "CK"]

    @staticmethod
    def expected(stream: bytes) -> list[str]:
        """What the program prints for `stream` (P and S lines), from link.Decoder."""
        from balloon_cli.link import Decoder

        dec = Decoder()
        lines = []
        for p in dec.feed(stream):
            t = p.tracking
            x16, y16, r16 = (round(v * 16) for v in (p.x, p.y, p.radius)) if t else (0, 0, 0)
            box = p.box or (0, 0, 0, 0)
            lines.append(" ".join(map(str, ["P", p.frame, p.flags, int(t),
                                            int(p.box is not None), p.target, p.dt_ms,
                                            x16, y16, r16, *box])))
        s = dec.stats()
        lines.append(" ".join(map(str, ["S", s["packets"], s["bad_crc"], s["bad_version"],
                                        s["bad_field"], s["skipped_bytes"], s["buffered"]])))
        return lines


@pytest.fixture(scope="session")
def c_decoder(tmp_path_factory) -> CDecoder:
    """The C decoder's test program, built with the system compiler (skip without one)."""
    cc = compiler("cc", "gcc", "clang")
    tmp = tmp_path_factory.mktemp("balloon_link_c")
    (tmp / "test_link.c").write_text(C_PROGRAM)
    exe = tmp / "test_link"
    proc = subprocess.run([cc, *C_FLAGS, "-I", str(LINK_HEADER.parent), str(tmp / "test_link.c"),
                           "-o", str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return CDecoder(exe)
