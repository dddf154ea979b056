"""Shared fixtures: where ../shared is, and a CLI runner with fixed width and no colour."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = (REPO / ".." / "shared").resolve()
SHARED_DATA = SHARED / "data"
VECTORS = SHARED / "reference" / "vectors"
TEST_DATA = Path(__file__).resolve().parent / "data"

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
