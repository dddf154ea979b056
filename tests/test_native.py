"""The compiled kernels (balloon_cli._native): built, used only when current, and equal to
the pure-Python code they replace on every output."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from balloon_cli import _native
from balloon_cli import profile as profiles
from balloon_cli.imlib import stats
from balloon_cli.pipeline.decisions import portable_modules
from balloon_cli.pipeline.detector import Detector
from tests.pipeline.synth import disc_frame, disc_profile

ROOT = Path(__file__).resolve().parents[1]
PURE = os.environ.get("BALLOON_NATIVE", "1").strip() in ("0", "no", "false", "off")
needs_native = pytest.mark.skipif(PURE, reason="BALLOON_NATIVE=0: pure-Python run")


@pytest.fixture(autouse=True)
def _fresh_loader():
    _native._load.cache_clear()
    _native._built.cache_clear()
    yield
    _native._load.cache_clear()
    _native._built.cache_clear()


@needs_native
def test_every_kernel_is_built_and_current():
    """`pip install` / `make native` compiled everything; a missing C compiler shows here."""
    st = _native.status()
    assert set(_native.PORTABLE) <= set(st)
    assert {p.stem for p in (ROOT / "balloon_cli" / "_native").glob("*.pyx")} <= set(st)
    assert all(v == "native" for v in st.values()), (
        f"{st}: run `make native` (needs Cython and a C compiler), or BALLOON_NATIVE=0")
    assert portable_modules().compiled


def test_a_changed_source_is_not_used(monkeypatch):
    monkeypatch.setenv("BALLOON_NATIVE", "1")
    monkeypatch.setattr(_native, "_built", lambda: {"means": "0" * 64})
    _native._load.cache_clear()
    assert _native.native("means") is None
    assert _native.status()["means"] == "stale"


def test_balloon_native_0_turns_everything_off(monkeypatch):
    monkeypatch.setenv("BALLOON_NATIVE", "0")
    assert _native.native("means") is None
    assert portable_modules().compiled is False
    with pytest.raises(RuntimeError, match="make native"):
        portable_modules(compiled=True)
    assert set(_native.status().values()) == {"off"}


def _pure_means(frame, rows, cols, monkeypatch):
    monkeypatch.setenv("BALLOON_NATIVE", "0")
    try:
        if frame.ndim == 3:
            return stats.ab_grid_means_bgr(frame, rows, cols)
        return stats.ab_grid_means_rgb565(frame, rows, cols)
    finally:
        monkeypatch.setenv("BALLOON_NATIVE", "1")


def _frames(rng):
    """Noise, flat patches (every cell's mean an exact integer: the float32 path), a
    saturated colour, odd sizes that the grid does not divide, 1-pixel cells."""
    noise = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    flat = np.full((160, 240, 3), (40, 190, 40), np.uint8)
    flat[:, 120:] = (128, 128, 128)
    patchy = noise.copy()
    patchy[20:200:3, :] = (200, 30, 30)
    odd = rng.integers(0, 256, (163, 251, 3), dtype=np.uint8)
    tiny = rng.integers(0, 256, (12, 18, 3), dtype=np.uint8)
    big = np.repeat(np.repeat(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8), 70, 0), 70, 1)
    return [(noise, 12, 18), (flat, 12, 18), (patchy, 12, 18), (odd, 12, 18), (tiny, 12, 18),
            (big, 1, 1), (big, 2, 3), (noise, 7, 5)]


@needs_native
def test_native_means_equal_numpy_bgr_and_rgb565(monkeypatch):
    assert _native.native("means") is not None
    rng = np.random.default_rng(7)
    risky_cases = 0
    for frame, rows, cols in _frames(rng):
        want = _pure_means(frame, rows, cols, monkeypatch)
        got = stats.ab_grid_means_bgr(frame, rows, cols)
        np.testing.assert_array_equal(got, want)
        assert stats.ab_grid_means_lists(frame, rows, cols) == want.tolist()
        f565 = _bgr565(frame)
        want565 = _pure_means(f565, rows, cols, monkeypatch)
        np.testing.assert_array_equal(stats.ab_grid_means_rgb565(f565, rows, cols), want565)
        assert stats.ab_grid_means_lists(f565, rows, cols) == want565.tolist()
        ch, cw = frame.shape[0] // rows, frame.shape[1] // cols
        sums = _native.native("means").ab_sums_565(_bgr565(frame),
                                                   stats._ab_table("nicla"), rows, cols, ch, cw)
        risky_cases += int(((sums - 128 * ch * cw) % (ch * cw) == 0).sum())
    assert risky_cases > 20  # the float32 (exact-integer) path was exercised


def _bgr565(frame):
    b, g, r = (frame[..., i].astype(np.uint16) for i in range(3))
    return (b >> 3) | ((g >> 2) << 5) | ((r >> 3) << 11)


def _run(profile, frames, compiled):
    det = Detector(profile, kernels="compiled" if compiled else "pure")
    assert det._mods.compiled is compiled and det.compiled is compiled
    out = [det.step(f) for f in frames]
    return out, det.confidence, det.state


def _same(a, b):
    ra, ca, sa = a
    rb, cb, sb = b
    for x, y in zip(ra, rb):
        assert (x.detected, x.blob, x.tracking, x.track_x, x.track_y, x.radius, x.n_blobs) == (
            y.detected, y.blob, y.tracking, y.track_x, y.track_y, y.radius, y.n_blobs), x.index
        np.testing.assert_array_equal(x.cells, y.cells)
        np.testing.assert_array_equal(x.confidence, y.confidence)  # bit for bit
    assert ca == cb
    assert (sa.x, sa.p, sa.s, sa.tracking) == (sb.x, sb.p, sb.s, sb.tracking)


def _clip(n=60):
    frames = [disc_frame(i) for i in range(n)]
    # a gap (the track is lost, the grid decays, the lock resets), then the disc again
    frames[25:33] = [np.full_like(frames[0], 128)] * 8
    return frames


@needs_native
@pytest.mark.parametrize("legacy", [False, True])
def test_compiled_decisions_equal_the_py_files(legacy):
    profile = disc_profile(legacy=legacy)
    frames = _clip()
    _same(_run(profile, frames, True), _run(profile, frames, False))


@needs_native
def test_compiled_decisions_equal_with_a_background_model():
    profile = profiles.load(ROOT / "profiles" / "green.toml")
    assert "components" in Detector(profile).params  # the models loop, not the plain one
    frames = [disc_frame(i, (240, 160)) for i in range(30)]
    _same(_run(profile, frames, True), _run(profile, frames, False))


@needs_native
@pytest.mark.shared_data
def test_compiled_decisions_equal_on_real_frames(shared_data):
    import cv2

    paths = sorted((shared_data / "nicla_frames").glob("*.jpg"))[:40]
    if not paths:
        pytest.skip("no nicla_frames")
    frames = [cv2.imread(str(p)) for p in paths]
    profile = profiles.load(ROOT / "profiles" / "green.toml")
    _same(_run(profile, frames, True), _run(profile, frames, False))


@needs_native
def test_changed_cells_recomputes_only_changed_cells_and_stays_exact(monkeypatch):
    """A stream with a still background, a moving patch, a flat (float32-path) region,
    a frame-size change and a fully new frame: every frame's means equal the pure ones."""
    from balloon_cli.pipeline.measure import CellMeans

    rng = np.random.default_rng(3)
    base = rng.integers(0, 256, (160, 240, 3), dtype=np.uint8)
    base[:, :60] = (40, 190, 40)
    frames = []
    for i in range(12):
        f = base.copy()
        f[20 + 5 * i: 50 + 5 * i, 30 + 9 * i: 70 + 9 * i] = (200, 40, 90)
        f[100, 100 + i] ^= 1  # one changed pixel is enough to recompute its cell
        frames.append(f)
    frames.append(rng.integers(0, 256, (160, 240, 3), dtype=np.uint8))
    frames.append(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8))  # new geometry
    frames.append(frames[-1].copy())
    cm = CellMeans(12, 18)
    for f in frames:
        assert _lists(cm(f)) == _pure_means(f, 12, 18, monkeypatch).tolist()
    stream = cm._local.fn
    assert stream.reused == 12 * 18  # the last frame repeats the one before: all reused
    f565 = _bgr565(frames[3])
    assert _lists(cm(f565)) == _pure_means(f565, 12, 18, monkeypatch).tolist()
    g565 = f565.copy()
    g565[5, 5] ^= 0x0800
    assert _lists(cm(g565)) == _pure_means(g565, 12, 18, monkeypatch).tolist()
    assert cm._local.fn.computed == 12 * 18 + 1


def _lists(means):
    return [[list(ab) for ab in row] for row in means]


@needs_native
def test_changed_cells_share_the_unchanged_rows_and_cells():
    """The result is immutable nested tuples; an unchanged row is the previous result's
    own tuple, and in a changed row only the recomputed cells are new objects."""
    from balloon_cli.pipeline.measure import CellMeans

    rng = np.random.default_rng(5)
    f = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    cm = CellMeans(12, 18)
    a = cm(f)
    assert isinstance(a, tuple) and all(isinstance(row, tuple) for row in a)
    b = cm(f.copy())
    assert a == b and all(x is y for x, y in zip(a, b))
    g = f.copy()
    g[45, 40] ^= 0xFF  # pixel (x 40, y 45): cell row 2 (20-pixel rows), column 2 (17-pixel columns)
    c = cm(g)
    assert [x is y for x, y in zip(b, c)] == [r != 2 for r in range(12)]
    assert [x is y for x, y in zip(b[2], c[2])] == [col != 2 for col in range(18)]


@needs_native
def test_native_means_read_strided_views(monkeypatch):
    """Crops and column slices of bigger frames are read in place or copied, never misread."""
    from balloon_cli.pipeline.measure import CellMeans

    rng = np.random.default_rng(11)
    wide = rng.integers(0, 256, (250, 340, 3), dtype=np.uint8)
    wide565 = _bgr565(wide)
    views = [wide[5:245, 7:327], wide[::-1][:240, :320], wide[:, ::2][:240, :160],
             wide565[5:245, 7:327], wide565[:, 1::2][:240, :160]]
    for v in views:
        want = _pure_means(v, 12, 18, monkeypatch).tolist()
        assert stats.ab_grid_means_lists(v, 12, 18) == want
        cm = CellMeans(12, 18)
        assert _lists(cm(v)) == want and _lists(cm(v)) == want


@needs_native
def test_tuple_grid_shares_cells_whose_values_did_not_change():
    """TupleGrid: values equal arr.tolist() as tuples; a cell keeps its tuple object while
    its (a, b) stays the same, a row its row tuple while none of its cells change."""
    grid = _native.native("means").TupleGrid(3, 4)
    rng = np.random.default_rng(1)
    a = rng.integers(-128, 128, (3, 4, 2)).astype(np.int32)
    a[0, 0] = (0, 0)  # zeros, like the buffer's initial state, are still set on the first call
    first = grid(a)
    assert first == tuple(tuple(tuple(ab) for ab in row) for row in a.tolist())
    # integer-valued floats: the compiled decisions read them without an int conversion
    assert all(type(v) is float and v.is_integer() for row in first for ab in row for v in ab)
    b = a.copy()
    b[1, 2] = (b[1, 2, 0], b[1, 2, 1] + 1)
    second = grid(b)
    assert second[1][2] == tuple(b[1, 2].tolist())
    assert second[0] is first[0] and second[2] is first[2]  # unchanged rows
    assert [x is y for x, y in zip(first[1], second[1])] == [True, True, False, True]
    third = grid(a)  # back to the first values: new objects, the same values
    assert third == first and third[1][2] is not second[1][2]
    with pytest.raises(ValueError, match=r"expected a \(3, 4, 2\) array"):
        grid(np.zeros((3, 5, 2), np.int32))


@needs_native
def test_pure_kernels_run_no_compiled_code(monkeypatch):
    """Detector(kernels="pure") is chosen once: no compiled kernel is even looked up, and
    it gives what the compiled one gives."""
    import balloon_cli.imlib.blobs as imblobs
    import balloon_cli.pipeline.measure as measure
    import balloon_cli.pipeline.resize as resize
    from balloon_cli.pipeline.decisions import choose_kernels

    profile, frames = disc_profile(), _clip()
    want = _run(profile, frames, True)

    def refuse(name):
        raise AssertionError(f"the pure detector looked up the compiled {name!r}")

    for module, attr in ((_native, "native"), (imblobs, "_native"), (measure, "_native"),
                         (resize, "_native")):
        monkeypatch.setattr(module, attr, refuse)
    _same(_run(profile, frames, False), want)
    with pytest.raises(ValueError, match="kernels must be one of auto, compiled, pure"):
        choose_kernels("fast")
