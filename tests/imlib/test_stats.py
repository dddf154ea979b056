"""get_statistics and the grid means."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli.imlib import Statistics, grid_channel_means, grid_means, lab_table, rgb565_to_lab, statistics

from .conftest import check_packed

FIELDS = [f.name for f in dataclasses.fields(Statistics)]


def _lab(l: int, a: int, b: int, shape: tuple[int, int]) -> np.ndarray:
    out = np.empty(shape + (3,), dtype=np.int8)
    out[...] = (l, a, b)
    return out


def test_floor_of_negative_mean() -> None:
    lab = _lab(50, 0, 0, (1, 3))
    lab[0, 0, 1] = -1  # A = -1, 0, 0: mean -1/3 -> floor -1 (not 0)
    lab[0, 0, 2] = -2  # B = -2, 0, 0: mean -2/3 -> -1
    s = statistics(lab)
    assert (s.a_mean, s.b_mean, s.l_mean) == (-1, -1, 50)
    assert (s.a_min, s.a_max, s.a_median, s.a_mode) == (-1, 0, 0, 0)


def test_float32_trap_for_n_41_gives_one_less() -> None:
    # 41 * float32(1/41) < 1, so a uniform positive value comes out one lower.
    assert np.float32(41) * (np.float32(1) / np.float32(41)) < 1
    s = statistics(_lab(60, 10, -10, (1, 41)))
    assert (s.l_mean, s.a_mean) == (59, 9)
    # Negative values: v * p > v, floor gives the value itself.
    assert s.b_mean == -10
    # N = 40 has no trap.
    assert statistics(_lab(60, 10, -10, (5, 8))).a_mean == 10


def test_roi_is_clipped_to_the_image() -> None:
    rng = np.random.default_rng(3)
    lab = rgb565_to_lab(rng.integers(0, 65536, (20, 30), dtype=np.uint16))
    assert statistics(lab, (-5, -4, 10, 10)) == statistics(lab[:6, :5])
    assert statistics(lab, (25, 15, 100, 100)) == statistics(lab[15:, 25:])
    assert statistics(lab, None) == statistics(lab, (0, 0, 30, 20))
    with pytest.raises(ValueError):
        statistics(lab, (40, 0, 5, 5))


def test_grid_means_geometry_and_channels() -> None:
    lab = _lab(0, 0, 0, (24, 36))
    for r in range(3):
        for c in range(4):
            lab[r * 8 : (r + 1) * 8, c * 9 : (c + 1) * 9] = (10 * r, c - 2, r + c)
    lab[:, 36 - 0 :] = 0
    g = grid_means(lab, 3, 4)
    assert g.shape == (3, 4, 3)
    for r in range(3):
        for c in range(4):
            # N = 72 has no float32 trap, so uniform cells give their value.
            assert g[r, c].tolist() == [10 * r, c - 2, r + c]
    ab = grid_means(lab, 3, 4, channels=(1, 2))
    assert (ab[..., 0] == 0).all() and np.array_equal(ab[..., 1:], g[..., 1:])
    assert np.array_equal(grid_channel_means(lab[..., 1], 3, 4, 1), g[..., 1])
    with pytest.raises(ValueError):
        grid_means(lab, 30, 40)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(1, 4),
    cols=st.integers(1, 4),
    cell=st.sampled_from([(1, 1), (1, 41), (5, 11), (20, 13), (13, 13), (4, 30)]),
    palette=st.integers(1, 6),
)
def test_grid_means_equal_per_cell_statistics(seed: int, rows: int, cols: int, cell: tuple[int, int], palette: int) -> None:
    rng = np.random.default_rng(seed)
    colours = rng.integers(0, 65536, palette, dtype=np.uint16)
    frame = colours[rng.integers(0, palette, (rows * cell[0] + 1, cols * cell[1] + 2))]
    lab = rgb565_to_lab(frame)
    g = grid_means(lab, rows, cols)
    ch, cw = lab.shape[0] // rows, lab.shape[1] // cols
    for r in range(rows):
        for c in range(cols):
            s = statistics(lab, (c * cw, r * ch, cw, ch))
            assert g[r, c].tolist() == [s.l_mean, s.a_mean, s.b_mean]


def _cases(stats_vectors: dict[str, np.ndarray]):
    check_packed(stats_vectors, "pixels", len(stats_vectors["w"]))  # no case or pixel unread
    pixels, offsets = stats_vectors["pixels"], stats_vectors["offsets"]
    for i in range(len(stats_vectors["w"])):
        yield i, pixels[offsets[i] : offsets[i + 1]].reshape(int(stats_vectors["h"][i]), int(stats_vectors["w"][i]))


@pytest.mark.vectors
def test_statistics_match_firmware_vectors(stats_vectors: dict[str, np.ndarray], vector_counts) -> None:
    table = lab_table("nicla")
    mismatches = []
    cases = pixels = 0
    for i, px in _cases(stats_vectors):
        cases, pixels = cases + 1, pixels + px.size
        got = statistics(table[px])
        for name in FIELDS:
            if getattr(got, name) != int(stats_vectors[name][i]):
                mismatches.append((i, str(stats_vectors["kind"][i]), name, getattr(got, name), int(stats_vectors[name][i])))
    assert len(FIELDS) == 24 and mismatches == []
    assert [cases, pixels] == vector_counts("stats.npz")  # public set: 404 cases, 182395 pixels


@pytest.mark.vectors
def test_vectors_exercise_the_float32_trap(stats_vectors: dict[str, np.ndarray]) -> None:
    differs = sum(int((stats_vectors[f"{c}_mean"] != stats_vectors[f"{c}_mean_exact_floor"]).sum()) for c in "lab")
    assert differs > 0  # the exact-floor reference is wrong there; we are not (previous test)


@pytest.mark.vectors
def test_grid_means_match_firmware_vectors(stats_vectors: dict[str, np.ndarray], vector_counts) -> None:
    table = lab_table("nicla")
    mismatches = cases = 0
    for i, px in _cases(stats_vectors):
        cases += 1
        got = grid_means(table[px], 1, 1)[0, 0]
        expected = [int(stats_vectors[f"{c}_mean"][i]) for c in "lab"]
        mismatches += int((got != expected).sum())
    assert mismatches == 0 and cases == vector_counts("stats.npz")[0]
