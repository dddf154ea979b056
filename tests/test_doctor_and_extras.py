"""`balloon doctor`, and the optional extras: a clear error naming the extra when a flag
needs one that is missing, and everything else working without them."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

from balloon_cli import profile as profiles


def test_doctor_against_the_emulated_camera(cli):
    r = cli("doctor", "--port", "emu://nicla", "--json")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["camera"] == {"port": "emu://nicla", "firmware": "4.8.1", "board": "NICLAV"}
    assert got["python"] == sys.version.split()[0]
    assert got["packages"]["numpy"] == np.__version__
    assert set(got["kernels"]) >= {"means", "portable.frame"}
    assert got["compiled"] == all(v == "native" for v in got["kernels"].values())
    r = cli("doctor")
    assert r.exit_code == 0 and "compiled kernels" in r.stdout and "[plot]" in r.stdout


def test_doctor_reports_a_camera_that_does_not_answer(cli):
    r = cli("doctor", "--port", "/dev/no-such-camera", "--json")
    assert r.exit_code == 0
    cam = json.loads(r.stdout)["camera"]
    assert cam["port"] == "/dev/no-such-camera" and "no such port" in cam["error"]


def test_plot_without_matplotlib_names_the_extra(cli, tmp_path, monkeypatch):
    samples = tmp_path / "s.csv"
    rng = np.random.default_rng(0)
    ab = rng.normal((-20, 15), 4, (300, 2)).round()
    samples.write_text("a,b\n" + "\n".join(f"{a:g},{b:g}" for a, b in ab) + "\n")
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # import matplotlib -> ImportError
    r = cli("fit", samples, "-o", tmp_path / "p.toml", "--plot", tmp_path / "p.png")
    assert r.exit_code == 1 and not (tmp_path / "p.toml").exists()
    assert r.stderr.strip() == ("balloon: error: --plot needs matplotlib, which is not "
                                "installed (pip install 'balloon-cli[plot]')")
    r = cli("fit", samples, "-o", tmp_path / "p.toml")   # no --plot: no matplotlib needed
    assert r.exit_code == 0, r.stderr


def test_mixture_without_scikit_learn_names_the_extra_and_backgrounds_need_none(
        cli, tmp_path, monkeypatch):
    from balloon_cli.colour.mixture import fit_background, fit_mixture

    rng = np.random.default_rng(1)
    ab = np.vstack([rng.normal((-20, 15), 3, (300, 2)), rng.normal((10, -10), 3, (300, 2))])
    with_sklearn = fit_mixture(ab, 1)
    monkeypatch.setitem(sys.modules, "sklearn", None)
    monkeypatch.setitem(sys.modules, "sklearn.mixture", None)
    # K = 1 (every background model of the recipe) is closed form: no scikit-learn
    bg = fit_background(ab, k=1)
    assert len(bg.components) == 1
    assert np.allclose(fit_mixture(ab, 1).means, with_sklearn.means)
    samples = tmp_path / "s.csv"
    samples.write_text("a,b\n" + "\n".join(f"{a:.0f},{b:.0f}" for a, b in ab) + "\n")
    r = cli("fit", samples, "-o", tmp_path / "m.toml", "--model", "mixture", "-k", "2")
    assert r.exit_code == 1 and "pip install 'balloon-cli[mixture]'" in r.stderr
    assert "needs scikit-learn, which is not installed" in r.stderr


def test_eval_says_how_to_get_the_kernels_when_pure_python_ran(monkeypatch, capsys):
    from balloon_cli.cli import console
    from balloon_cli.cli import eval as eval_cli

    @dataclasses.dataclass
    class Report:
        compiled: bool
        float32: bool = False

    lines = []
    monkeypatch.setattr(console, "warn", lines.append)
    monkeypatch.delenv("BALLOON_NATIVE", raising=False)  # the kernels are wanted
    eval_cli._warn_pure(Report(compiled=True))
    assert lines == []
    eval_cli._warn_pure(Report(compiled=False))
    assert len(lines) == 1 and "pure Python ran" in lines[0] and "make native" in lines[0]
    monkeypatch.setenv("BALLOON_NATIVE", "0")    # asked for: no warning
    eval_cli._warn_pure(Report(compiled=False))
    assert len(lines) == 1


def test_the_k1_closed_form_equals_em():
    from sklearn.mixture import GaussianMixture

    from balloon_cli.colour.mixture import QUANTISATION_VARIANCE, fit_mixture

    ab = np.random.default_rng(2).normal((3, -4), (5, 2), (2000, 2)).round()
    ours = fit_mixture(ab, 1)
    gm = GaussianMixture(1, covariance_type="full", reg_covar=QUANTISATION_VARIANCE,
                         random_state=0).fit(ab)
    assert np.allclose(ours.means, gm.means_) and np.allclose(ours.covariances, gm.covariances_)
    assert abs(ours.bic[1] - gm.bic(ab)) < 1e-6 * abs(gm.bic(ab))
    assert profiles.Profile  # the module imports without scikit-learn at import time
