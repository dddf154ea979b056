"""Fixtures for the imlib tests: the golden vectors in ../shared/reference/vectors.

Every fixture that needs the vectors skips the test cleanly when the directory
(or the one file) is absent, so CI without ../shared still runs the unit tests.
"""

from __future__ import annotations

import json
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
