"""Mixture and background colour models: schema, params, the portable decision, op counts,
fitting, `balloon fit --model/--background/--frames`, and camera parity."""

from __future__ import annotations

import ast
import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli import profile as P
from balloon_cli.colour import mixture as cm
from balloon_cli.colour.samples import write_csv
from balloon_cli.errors import FitError, ProfileError
from balloon_cli.pipeline import Detector, params_from_profile
from balloon_cli.pipeline.params import MODEL_PARAM_KEYS, PARAM_KEYS
from balloon_cli.pipeline.portable.confidence import new_confidence_grid, update_confidence

GREEN = P.Colour(mean=(-30.0, 25.0), covariance=((30.0, -10.0), (-10.0, 40.0)))
COMP_A = P.Component(0.6, (-30.0, 25.0), ((20.0, -5.0), (-5.0, 30.0)))
COMP_B = P.Component(0.4, (-10.0, 12.0), ((8.0, 1.0), (1.0, 6.0)))
WHITE = P.Background(1.5, (P.Component(1.0, (-2.0, 3.0), ((6.0, 0.0), (0.0, 9.0))),),
                     n_samples=100)
MIXTURE = P.Colour(mean=(-22.0, 20.0), covariance=((80.0, -30.0), (-30.0, 70.0)),
                   model="mixture", components=(COMP_A, COMP_B), background=WHITE)


def _profile(colour: P.Colour, **det) -> P.Profile:
    p = P.Profile.new("m").with_colour(colour)
    return dataclasses.replace(p, detector=dataclasses.replace(p.detector, **det)) if det else p


# ------------------------------------------------------------------------- schema

def test_mixture_profile_round_trips_and_gaussian_files_are_unchanged(tmp_path):
    p = _profile(MIXTURE)
    path = tmp_path / "m.toml"
    P.dump(p, path)
    text = path.read_text()
    assert 'model = "mixture"' in text and "[[colour.components]]" in text
    assert "[colour.background]" in text and "[[colour.background.components]]" in text
    assert P.load(path) == p
    plain = P.dumps(_profile(GREEN))
    assert "components" not in plain and "background" not in plain


@pytest.mark.parametrize("kwargs, match", [
    (dict(model="mixture"), r"colour.components = 0 is invalid: model = \"mixture\" needs 1 to 3"),
    (dict(model="gaussian", components=(COMP_A,)), r"colour.components = 1 is invalid: only"),
    (dict(model="mixture", components=(COMP_A,) * 4), r"needs 1 to 3"),
    (dict(model="mixture", components=(COMP_A, COMP_B, COMP_A), background=WHITE),
     r"colour.background.components = 1 is invalid: colour and background components "
     r"together must be at most 3"),
    (dict(model="kmeans"), r"colour.model = 'kmeans' is invalid: must be one of gaussian, "
                           r"mixture"),
])
def test_colour_validation_names_key_value_and_allowed(kwargs, match):
    with pytest.raises(ProfileError, match=match):
        P.Colour(mean=(0, 0), covariance=((1, 0), (0, 1)), **kwargs)


def test_component_and_background_validation():
    with pytest.raises(ProfileError, match=r"colour.components.weight = 0 is invalid"):
        P.Component(0, (0, 0), ((1, 0), (0, 1)))
    with pytest.raises(ProfileError, match=r"colour.components.covariance = .* symmetric"):
        P.Component(1, (0, 0), ((1, 0.5), (0, 1)))
    with pytest.raises(ProfileError, match=r"colour.background.weight = -1 is invalid"):
        P.Background(-1, (COMP_A,))
    with pytest.raises(ProfileError, match=r"colour.background.components = 0 is invalid"):
        P.Background(1, ())
    with pytest.raises(ProfileError, match=r"missing key colour.background.components"):
        P.from_dict({"profile": {"name": "x"},
                     "colour": {"mean": [0, 0], "covariance": [[1, 0], [0, 1]],
                                "background": {"weight": 1.0}}})
    with pytest.raises(ProfileError, match=r"unknown key colour.components.sigma"):
        P.from_dict({"profile": {"name": "x"},
                     "colour": {"model": "mixture", "mean": [0, 0],
                                "covariance": [[1, 0], [0, 1]],
                                "components": [{"weight": 1, "mean": [0, 0], "sigma": 1}]}})


finite = st.floats(-100, 100, allow_nan=False)


@st.composite
def components(draw):
    a = draw(st.floats(0.5, 50))
    c = draw(st.floats(0.5, 50))
    b = draw(st.floats(-0.9, 0.9)) * math.sqrt(a * c)
    return P.Component(draw(st.floats(0.01, 1.0)), (draw(finite), draw(finite)),
                       ((a, b), (b, c)))


@st.composite
def model_colours(draw):
    k = draw(st.integers(1, 3))
    comps = tuple(draw(components()) for _ in range(k))
    bg = None
    if k < 3 and draw(st.booleans()):
        bg = P.Background(draw(st.floats(0, 5)), tuple(draw(components()) for _ in range(
            draw(st.integers(1, 3 - k)))), n_samples=draw(st.integers(0, 10 ** 6)))
    model = draw(st.sampled_from(["mixture", "gaussian"])) if k == 1 else "mixture"
    return P.Colour(mean=(draw(finite), draw(finite)), covariance=((4.0, 1.0), (1.0, 5.0)),
                    epsilon=draw(st.floats(0, 10)), model=model,
                    components=comps if model == "mixture" else (), background=bg)


@settings(max_examples=60, deadline=None)
@given(model_colours())
def test_model_colours_round_trip(colour):
    p = P.Profile.new("x").with_colour(colour)
    assert P.loads(P.dumps(p)) == p
    params = params_from_profile(p)
    assert ast.literal_eval(repr(params)) == params


# ------------------------------------------------------------------------- params + decision

def test_gaussian_params_are_exactly_the_seeds_keys():
    assert tuple(params_from_profile(_profile(GREEN))) == PARAM_KEYS
    p = params_from_profile(_profile(MIXTURE))
    assert tuple(p) == PARAM_KEYS + MODEL_PARAM_KEYS
    assert len(p["components"]) == 2 and len(p["background"]) == 1
    assert p["bg_weight"] == 1.5


def test_cholesky_rows_give_the_mahalanobis_distance():
    rng = np.random.default_rng(1)
    ab = rng.uniform(-60, 60, size=(500, 2))
    for comp in (COMP_A, COMP_B):
        q = cm.cholesky_row(comp.mean, comp.covariance, 0.2)
        prec = np.linalg.inv(np.array(comp.covariance) + 0.2 * np.eye(2))
        d = ab - comp.mean
        ref = np.einsum("ni,ij,nj->n", d, prec, d)
        u = q[2] * d[:, 0] + q[3] * d[:, 1]
        v = q[4] * d[:, 1]
        np.testing.assert_allclose(u * u + v * v, ref, rtol=1e-9)


def _grid(rng, rows, cols):
    return [[[int(x) for x in rng.integers(-60, 60, size=2)] for _ in range(cols)]
            for _ in range(rows)]


@pytest.mark.parametrize("colour", [MIXTURE, dataclasses.replace(MIXTURE, background=None),
                                    dataclasses.replace(GREEN, background=WHITE)])
def test_portable_models_decision_matches_numpy(colour):
    params = params_from_profile(_profile(colour, sensitivity=1.2))
    rng = np.random.default_rng(7)
    means = _grid(rng, params["grid_rows"], params["grid_cols"])
    conf = new_confidence_grid(params)
    filled = update_confidence(conf, means, params)
    flat = np.array([ab for row in means for ab in row], dtype=np.float64)
    want = cm.cell_pass(flat, params).reshape(params["grid_rows"], params["grid_cols"])
    assert sorted(filled) == [tuple(rc) for rc in np.argwhere(want).tolist()]
    assert filled, "the test grid should pass some cells"


def test_background_suppresses_only_what_it_explains_better():
    with_bg = params_from_profile(_profile(dataclasses.replace(GREEN, background=WHITE),
                                           sensitivity=200.0))
    no_bg = params_from_profile(_profile(dataclasses.replace(
        GREEN, background=dataclasses.replace(WHITE, weight=0.0)), sensitivity=200.0))
    assert no_bg["background"] == []  # weight 0: nothing to evaluate on the camera
    cells = np.array([[-30, 25], [-3, 3], [-12, 12]], dtype=np.float64)
    assert cm.cell_pass(cells, no_bg).tolist() == [True, True, True]
    assert cm.cell_pass(cells, with_bg).tolist() == [True, False, True]


# ------------------------------------------------------------------------- op counts

class Counted:
    """A number that counts the arithmetic and comparisons done with it."""

    ops = 0

    def __init__(self, v):
        self.v = v.v if isinstance(v, Counted) else v

    @staticmethod
    def _v(x):
        return x.v if isinstance(x, Counted) else x

    def _op(self, other, f):
        Counted.ops += 1
        return Counted(f(self.v, Counted._v(other)))

    def _cmp(self, other, f):
        Counted.ops += 1
        return f(self.v, Counted._v(other))

    __add__ = lambda s, o: s._op(o, lambda a, b: a + b)  # noqa: E731
    __radd__ = lambda s, o: s._op(o, lambda a, b: b + a)  # noqa: E731
    __sub__ = lambda s, o: s._op(o, lambda a, b: a - b)  # noqa: E731
    __rsub__ = lambda s, o: s._op(o, lambda a, b: b - a)  # noqa: E731
    __mul__ = lambda s, o: s._op(o, lambda a, b: a * b)  # noqa: E731
    __rmul__ = lambda s, o: s._op(o, lambda a, b: b * a)  # noqa: E731
    __truediv__ = lambda s, o: s._op(o, lambda a, b: a / b)  # noqa: E731
    __rtruediv__ = lambda s, o: s._op(o, lambda a, b: b / a)  # noqa: E731
    __lt__ = lambda s, o: s._cmp(o, lambda a, b: a < b)  # noqa: E731
    __gt__ = lambda s, o: s._cmp(o, lambda a, b: a > b)  # noqa: E731
    __le__ = lambda s, o: s._cmp(o, lambda a, b: a <= b)  # noqa: E731
    __ge__ = lambda s, o: s._cmp(o, lambda a, b: a >= b)  # noqa: E731


def count_ops(params, ab):
    """Operations of update_confidence on a 1x1 grid holding `ab` (grid value Counted too)."""
    p = dict(params, grid_rows=1, grid_cols=1)
    Counted.ops = 0
    update_confidence([[Counted(0.0)]], [[(Counted(ab[0]), Counted(ab[1]))]], p)
    return Counted.ops


@pytest.mark.parametrize("colour", [
    GREEN, dataclasses.replace(MIXTURE, background=None), MIXTURE,
    dataclasses.replace(MIXTURE, components=(COMP_A, COMP_B, COMP_A), background=None),
    dataclasses.replace(GREEN, background=dataclasses.replace(WHITE, components=(
        WHITE.components[0], WHITE.components[0])))])
def test_op_counts_are_what_the_code_does_and_within_twice_the_gaussian(colour):
    params = params_from_profile(_profile(colour, sensitivity=0.8))
    counts = cm.op_counts(params)
    passing = (-30, 25)  # close to the colour, far from the background
    failing = (60, -60)
    assert cm.cell_pass(np.array([passing], float), params)[0]
    assert not cm.cell_pass(np.array([failing], float), params)[0]
    assert count_ops(params, passing) == counts.pass_max
    assert count_ops(params, failing) == counts.fail
    assert counts.worst_ratio <= 2.0, counts


# ------------------------------------------------------------------------- fitting

def _two_clusters(n=1500, seed=3):
    rng = np.random.default_rng(seed)
    a = rng.multivariate_normal([-30, 25], [[10, 0], [0, 10]], size=n)
    b = rng.multivariate_normal([-8, 10], [[4, 1], [1, 4]], size=n // 2)
    return np.vstack([a, b]).round()


def test_fit_mixture_chooses_k_by_bic_and_is_deterministic():
    ab = _two_clusters()
    fit = cm.fit_mixture(ab)
    assert fit.k == 2 and set(fit.bic) == {1, 2, 3} and min(fit.bic, key=fit.bic.get) == 2
    means = sorted(map(tuple, fit.means.round()))
    assert means[0][0] == pytest.approx(-30, abs=1) and means[1][0] == pytest.approx(-8, abs=1)
    again = cm.fit_mixture(ab)
    np.testing.assert_array_equal(fit.means, again.means)
    with pytest.raises(FitError, match="--components = 5 is invalid"):
        cm.fit_mixture(ab, 5)


def test_cli_fit_mixture_with_background(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_csv(tmp_path / "green.csv", _two_clusters())
    rng = np.random.default_rng(4)
    write_csv(tmp_path / "white.csv",
              rng.multivariate_normal([-2, 3], [[5, 0], [0, 8]], size=800).round())
    r = cli("fit", tmp_path / "green.csv", "--model", "mixture", "--background",
            tmp_path / "white.csv", "--background-weight", "1.5")
    assert r.exit_code == 0, r.stderr
    p = P.load(tmp_path / "profiles" / "green.toml")
    assert p.colour.model == "mixture" and len(p.colour.components) == 2
    assert p.colour.background.weight == 1.5 and p.colour.background.sources[0].file == \
        "white.csv"
    assert "background" in r.stdout and "still pass" in r.stdout
    r = cli("fit", tmp_path / "green.csv", "--model", "mixture", "-k", "3", "--background",
            tmp_path / "white.csv", "-o", "bad")
    assert r.exit_code != 0 and "--components = 3 is invalid" in r.stderr




def test_cli_fit_from_frames_and_boxes(cli, stills, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    frames, boxes = stills
    r = cli("fit", "--frames", frames, "--boxes", boxes, "--holdout-every", "3")
    assert r.exit_code == 0, r.stderr
    p = P.load(tmp_path / "profiles" / "green.toml")
    assert p.colour.background is not None and p.colour.n_samples > 20
    assert p.colour.sources[0].file == "boxes.csv"
    # the disc's colour is what the detector measures inside the boxes
    from balloon_cli.scoring.stills import score_stills
    from balloon_cli.truth.boxes import load_boxes, load_frames

    table = load_boxes(boxes)
    score = score_stills(load_frames(frames, table), p)
    assert score.hits == 6 and score.false_locks == 0
    assert p.colour.l_mean_max == 0 and "l_mean_max" not in \
        (tmp_path / "profiles" / "green.toml").read_text()


def test_cli_fit_l_ceiling_from_the_boxes(cli, stills, tmp_path, monkeypatch):
    """--l-ceiling: the 95th percentile of the boxes' firmware mean L, + 5, rounded up,
    written into [colour] (the rest of the profile kept); refused without frames."""
    from balloon_cli.colour.frames import box_l_means
    from balloon_cli.truth.boxes import load_boxes, load_frames

    monkeypatch.chdir(tmp_path)
    frames, boxes = stills
    r = cli("fit", "--frames", frames, "--boxes", boxes, "--l-ceiling", "--json")
    assert r.exit_code == 0, r.stderr
    p = P.load(tmp_path / "profiles" / "green.toml")
    means = box_l_means(load_frames(frames, load_boxes(boxes)), p)
    assert means.size > 5
    want = math.ceil(np.percentile(means, 95) + 5)
    assert p.colour.l_mean_max == want == json.loads(r.stdout)["l_mean_max"]
    assert f"l_mean_max = {want}" in (tmp_path / "profiles" / "green.toml").read_text()
    write_csv(tmp_path / "green.csv", _two_clusters())
    r = cli("fit", tmp_path / "green.csv", "--l-ceiling", "-o", "other")
    assert r.exit_code == 1 and "--l-ceiling needs labelled frames" in r.stderr
    assert not (tmp_path / "profiles" / "other.toml").exists()
    # a refit without it replaces the colour model, ceiling and all: said, not silent
    r = cli("fit", tmp_path / "green.csv", "-o", "green")
    assert r.exit_code == 0, r.stderr
    assert P.load(tmp_path / "profiles" / "green.toml").colour.l_mean_max == 0
    assert f"had an L ceiling (l_mean_max = {want}); the new one has none" in r.stderr
    r = cli("fit", tmp_path / "green.csv", "-o", "green")
    assert r.exit_code == 0 and "L ceiling" not in r.stderr


# ------------------------------------------------------------------------- on the camera

def test_mixture_main_py_renders_and_matches_eval_on_the_emulated_camera(stills, tmp_path):
    """Parity for the models path: main.py on the emulator prints what the Detector does."""
    from balloon_cli.firmware.mainpy import render_main
    from balloon_cli.firmware.monitor import frame_line_body
    from balloon_cli.firmware.sim import run_script
    from balloon_cli.video import open_source

    frames_dir, _ = stills
    prof = _profile(dataclasses.replace(
        MIXTURE, components=(P.Component(0.5, (-45.0, 38.0), ((40.0, 0.0), (0.0, 40.0))),
                             COMP_B)), sensitivity=1.5)
    source = render_main(prof)  # validated with mpy-cross and the MicroPython syntax check
    assert "update_confidence_models" in source and "'components': [[" in source
    result = run_script(source, str(frames_dir), frames=40, fps=10.0)
    assert result.stopped == "frames", result.traceback
    lines = [ln for ln in result.output.splitlines() if ln.startswith("F,")]
    loop = result.source_frames[len(result.source_frames) - len(lines):]
    assert len(lines) >= 5
    frames = [f for _, _, f in open_source(str(frames_dir))]
    det = Detector(prof)
    tracked = 0
    for n, (line, k) in enumerate(zip(lines, loop)):
        r = det.step(frames[k % len(frames)], n)
        b = r.blob
        ref = frame_line_body(n, None, r.tracking, r.track_x, r.track_y, r.radius,
                              None if b is None else (b.x, b.y, b.w, b.h),
                              None if b is None else b.score)
        fields = line.rsplit(",", 1)[0].split(",")
        fields[2] = ""
        assert ",".join(fields) == ref, f"frame {n}"
        tracked += r.tracking
    assert tracked > 0
