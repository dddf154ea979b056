"""The closed-form Kalman predict/correct equal the matrix code they replaced, bit for bit.

The oracle is ``_reference_kalman`` (a frozen copy of the list-matrix implementation).
Every output float is compared by its bytes (so -0.0 != 0.0), every output value by its
type too, for the pure module and for the compiled one (``balloon_cli._native``), on
random states: symmetric and not, with exact 0.0, -0.0 and integers, legacy and not,
tracking and not.

The equality holds while no intermediate overflows (the matrix code multiplies the
literal 0.0 entries of A and H by every intermediate; 0.0 * inf is nan, the closed form
skips those products). Inputs are kept small enough for predict; correct can still
overflow dividing by a tiny determinant, and those draws are not compared.
"""

from __future__ import annotations

import math
import pickle
import random
import struct

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from balloon_cli import _native
from balloon_cli.pipeline.portable import kalman as pure_kalman

from . import _reference_kalman as ref

IMPLS = ["pure", "compiled"]


def _impl(name):
    if name == "pure":
        return pure_kalman
    mod = _native.native("portable.kalman")
    if mod is None:
        pytest.skip("compiled portable.kalman is not built, stale, or BALLOON_NATIVE=0")
    return mod


def _bits(v):
    """A value with its exact identity: floats by their bytes, ints and bools by type."""
    if isinstance(v, (list, tuple)):
        return (type(v).__name__, [_bits(e) for e in v])
    if isinstance(v, float):
        return ("float", struct.pack("<d", v).hex())
    if v is None:
        return None
    return (type(v).__name__, v)


def _state_bits(s):
    return {"x": _bits(s.x), "p": _bits(s.p), "s": _bits(s.s), "tracking": _bits(s.tracking)}


def _same(a, b):
    """a and b (KalmanStates) hold the same values bit for bit and type for type."""
    # Fast: pickle writes a float as its 8 IEEE bytes and keeps int/float/bool/list apart.
    if pickle.dumps((a.x, a.p, a.s, a.tracking)) == pickle.dumps((b.x, b.p, b.s, b.tracking)):
        return True
    assert _state_bits(a) == _state_bits(b)        # the readable difference
    return False


def _finite(s):
    vals = list(s.x) + [v for row in s.p for v in row] + list(s.s or [])
    return all(math.isfinite(v) for v in vals)


def _run(fn, *args):
    try:
        return fn(*args), None
    except ZeroDivisionError as exc:
        return None, type(exc)


def _check(mod, op, x, p, s, tracking, z, params):
    """`op` ("predict"/"correct") of `mod` on the state equals the oracle's, bit for bit.
    Returns False when the oracle overflowed (nothing compared)."""
    theirs = ref.KalmanState(list(x), [list(row) for row in p], s and list(s), tracking)
    ours = mod.KalmanState(list(x), [list(row) for row in p], s and list(s), tracking)
    before = pickle.dumps((ours.x, ours.p, ours.s))
    if op == "predict":
        want, want_exc = _run(ref.predict, theirs, params)
        got, got_exc = _run(mod.predict, ours, params)
    else:
        want, want_exc = _run(ref.correct, theirs, z, params)
        got, got_exc = _run(mod.correct, ours, z, params)
    assert pickle.dumps((ours.x, ours.p, ours.s)) == before, "the input state was modified"
    assert got_exc == want_exc
    if want_exc is not None:
        return True
    if not _finite(want):
        return False
    assert (got is ours) == (want is theirs)
    assert _same(got, want)
    return True


# ------------------------------------------------------------------------------ strategies

SPECIAL = [0.0, -0.0, 0, 1, -1, 2, 1.0, -1.0, 0.5, -0.5, 1e-3, 5e-324, -5e-324]
#: Small exact values: with many of them, products and sums are often exactly +-0.0
#: (1.0 - 1.0, 0.5 * -0.0, ...), which is where a dropped or misplaced ``0.0 +`` shows.
SPARSE = [0.0, -0.0, 0.0, -0.0, 0, 1.0, -1.0, 2.0, -0.5, 3]
ZEROS = [0.0, -0.0, 0]


def values(bound=1e6):
    """Floats (subnormals included), exact zeros of both signs and integers."""
    return st.one_of(st.sampled_from(ZEROS), st.sampled_from(SPECIAL),
                     st.floats(-bound, bound, allow_nan=False, allow_infinity=False),
                     st.integers(-1000, 1000))


@st.composite
def covariances(draw):
    m = [[draw(values()) for _ in range(4)] for _ in range(4)]
    if draw(st.booleans()):                       # symmetric, as the tracker keeps it
        for i in range(4):
            for j in range(i):
                m[i][j] = m[j][i]
    return m


@st.composite
def param_dicts(draw):
    small = values(1e3)
    return {"legacy": draw(st.booleans()), "dt": draw(small), "q": draw(small),
            "r": draw(small), "vel_alpha": draw(small), "vel_decay": draw(small),
            "pos_smooth_alpha": draw(small),
            "max_cov_trace": draw(st.one_of(values(1e13), st.sampled_from([1e300])))}


smoothed = st.one_of(st.none(), st.lists(values(), min_size=2, max_size=2))
FAST = settings(max_examples=300, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("impl", IMPLS)
@FAST
@given(x=st.lists(values(), min_size=4, max_size=4), p=covariances(), s=smoothed,
       tracking=st.booleans(), params=param_dicts())
def test_predict_is_the_matrix_code(impl, x, p, s, tracking, params):
    assert _check(_impl(impl), "predict", x, p, s, tracking, None, params)


@pytest.mark.parametrize("impl", IMPLS)
@FAST
@given(x=st.lists(values(), min_size=4, max_size=4), p=covariances(), s=smoothed,
       tracking=st.booleans(), z=st.tuples(values(), values()), params=param_dicts())
def test_correct_is_the_matrix_code(impl, x, p, s, tracking, z, params):
    if not _check(_impl(impl), "correct", x, p, s, tracking, z, params):
        event("oracle overflowed: not compared")


# ------------------------------------------------------------------ seeded bulk comparison

#: Where the seeded cases draw every value from (None: wide random floats, a few special).
#: "signs" makes the +-0.0 corners likely: a misplaced ``0.0 +`` in K (say) only shows
#: when some six values are zeros or have the right signs at once.
MODES = {"dense": (None, 3000), "sparse": (SPARSE, 6000),
         "signs": ([0.0, -0.0, 1.0, -1.0], 12000)}


def _rand_value(rng, scale, choices):
    if choices is not None:
        return rng.choice(choices)
    k = rng.random()
    if k < 0.08:
        return rng.choice(SPECIAL)
    if k < 0.15:
        return rng.randint(-50, 50)
    if k < 0.2:
        return rng.choice([-1.0, 1.0]) * 2.0 ** rng.randint(-1074, -1000)   # subnormal-ish
    return rng.uniform(-scale, scale) * 10.0 ** rng.randint(-6, 0)


def _rand_case(rng, choices):
    def v(scale):
        return _rand_value(rng, scale, choices)

    x = [v(500.0) for _ in range(4)]
    p = [[v(100.0) for _ in range(4)] for _ in range(4)]
    if rng.random() < 0.5:
        p = [[p[min(i, j)][max(i, j)] for j in range(4)] for i in range(4)]
    if rng.random() < 0.3:                          # positive definite, as in a real run
        for i in range(4):
            p[i][i] = abs(p[i][i]) + 1.0
    s = None if rng.random() < 0.3 else [v(500.0), v(500.0)]
    z = (v(500.0), v(500.0))
    params = {"legacy": rng.random() < 0.5, "dt": v(1.0), "q": v(10.0), "r": v(10.0),
              "vel_alpha": v(1.0), "vel_decay": v(1.0), "pos_smooth_alpha": v(1.0),
              "max_cov_trace": rng.choice([1e300, v(400.0), 400.0])}
    return x, p, s, rng.random() < 0.8, z, params


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("mode", sorted(MODES))
def test_seeded_random_states(impl, mode):
    mod = _impl(impl)
    choices, n = MODES[mode]
    rng = random.Random(f"kalman-{mode}")
    compared = 0
    for _ in range(n):
        x, p, s, tracking, z, params = _rand_case(rng, choices)
        compared += _check(mod, "predict", x, p, s, tracking, None, params)
        compared += _check(mod, "correct", x, p, s, tracking, z, params)
    assert compared > 1.8 * n            # few draws overflow (a tiny determinant)


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("legacy", [False, True])
def test_a_tracking_run(impl, legacy):
    """A target moving, lost and found again: predict/correct/smooth chained the way
    decide_frame chains them, compared at every step (covers the resets)."""
    mod = _impl(impl)
    rng = random.Random(7 + legacy)
    params = {"legacy": legacy, "dt": 0.025, "q": 3.0, "r": 10.0, "vel_alpha": 0.6,
              "vel_decay": 0.98, "pos_smooth_alpha": 0.8, "max_cov_trace": 400.0}
    ours = mod.kf_new(params)
    theirs = ref.kf_new(params)
    for step in range(400):
        seen = (step // 50) % 3 != 2
        z = (120 + 60 * math.sin(step / 17) + rng.gauss(0, 2),
             80 + 40 * math.cos(step / 23) + rng.gauss(0, 2))
        if step % 7 == 0:
            z = (int(z[0]), int(z[1]))
        ours, theirs = mod.predict(ours, params), ref.predict(theirs, params)
        assert _same(ours, theirs), step
        if seen:
            ours, theirs = mod.correct(ours, z, params), ref.correct(theirs, z, params)
            assert _same(ours, theirs), step
        ours, theirs = mod.smooth(ours, params), ref.smooth(theirs, params)
        assert _same(ours, theirs), step
