"""Fixtures for the imlib tests: the golden vectors in ../shared/reference/vectors.

Every fixture that needs the vectors skips the test cleanly when the directory
(or the one file) is absent, so CI without ../shared still runs the unit tests.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
VECTORS_DIR = REPO_ROOT / ".." / "shared" / "reference" / "vectors"


def _vector_file(name: str) -> Path:
    if not VECTORS_DIR.is_dir():
        pytest.skip(f"golden vectors not found at {VECTORS_DIR.resolve()}")
    path = VECTORS_DIR / name
    if not path.is_file():
        pytest.skip(f"{name} not present in {VECTORS_DIR.resolve()}")
    return path


def _load_npz(name: str) -> dict[str, np.ndarray]:
    with np.load(_vector_file(name), allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


@pytest.fixture(scope="session")
def vectors_dir() -> Path:
    """The vectors directory (skips when absent)."""
    if not VECTORS_DIR.is_dir():
        pytest.skip(f"golden vectors not found at {VECTORS_DIR.resolve()}")
    return VECTORS_DIR


@pytest.fixture(scope="session")
def lab_nicla_vectors() -> dict[str, np.ndarray]:
    """``lab_nicla.npz`` arrays."""
    return _load_npz("lab_nicla.npz")


@pytest.fixture(scope="session")
def lab_lut_vectors() -> dict[str, np.ndarray]:
    """``lab_lut.npz`` arrays (hidden set only; skips when absent)."""
    if VECTORS_DIR.is_dir() and not (VECTORS_DIR / "lab_lut.npz").is_file():
        pytest.skip("lab_lut.npz (the OpenMV Cam LUT table) ships only with the hidden vector "
                    "set, not the public one here; test_lut_table_follows_the_documented_formula "
                    "checks the LUT variant without it")
    return _load_npz("lab_lut.npz")


@pytest.fixture(scope="session")
def stats_vectors() -> dict[str, np.ndarray]:
    """``stats.npz`` arrays."""
    return _load_npz("stats.npz")


@pytest.fixture(scope="session")
def morph_vectors() -> dict[str, np.ndarray]:
    """``morph.npz`` arrays."""
    return _load_npz("morph.npz")


@pytest.fixture(scope="session")
def blob_cases() -> list[dict[str, Any]]:
    """The cases of ``blobs.json``, each with its decoded ``mask`` (uint8 array)."""
    doc = json.loads(_vector_file("blobs.json").read_text())
    assert doc["format"] == "openmv-find_blobs-golden-v1"
    cases = doc["cases"]
    for case in cases:
        mask = np.zeros((case["h"], case["w"]), dtype=np.uint8)
        for y, x, length, value in case["mask_rle"]:
            mask[y, x : x + length] = value
        case["mask"] = mask
    return cases


@pytest.fixture(scope="session")
def vector_counts(vectors_dir: Path):
    """``vector_counts("stats.npz")``: the numbers in that file's row of the vectors' own
    README table (e.g. ``[404, 182395]``: cases, pixels), to pin how many cases a test ran."""
    readme = (vectors_dir / "README.md").read_text(encoding="utf-8")

    def counts(name: str) -> list[int]:
        row = re.search(rf"^\| `{re.escape(name)}` \|[^\n]*\| ([^|\n]*) \|$", readme, re.M)
        assert row, f"the vectors README has no row for {name}"
        return [int(n.replace(",", "")) for n in re.findall(r"\d[\d,]*", row.group(1))]

    return counts


def check_packed(v: dict[str, np.ndarray], data: str, cases: int) -> None:
    """A packed vectors file holds exactly ``cases`` cases: every per-case array has that
    length and ``offsets`` cuts ``data`` into h*w-sized pieces with nothing left over."""
    per_case = [k for k in v if k not in (data, "outputs", "offsets")]
    assert {k: len(v[k]) for k in per_case} == {k: cases for k in per_case}
    offsets = v["offsets"].astype(np.int64)
    assert len(offsets) == cases + 1 and offsets[0] == 0 and offsets[-1] == len(v[data])
    assert np.array_equal(np.diff(offsets), v["h"].astype(np.int64) * v["w"].astype(np.int64))
    if "outputs" in v:
        assert len(v["outputs"]) == len(v[data])
