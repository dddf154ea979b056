"""`balloon fit` warns before a profile misleads, and `balloon sample` warns live.

The sample files are real: `balloon sample` over the emulated camera (emu://) on clips of a
balloon held still at the centre of the frame (`balloon synth --motion 0`), green and
purple. The left block of that clip sees only the grey background.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from balloon_cli import profile as P
from balloon_cli.cli import app
from balloon_cli.colour import checks

ENV = {"NO_COLOR": "1", "COLUMNS": "200", "TERM": "dumb"}


def _run(*args):
    result = CliRunner().invoke(app, [str(a) for a in args], env=ENV)
    return result


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """samples of the held green balloon (center), of the purple one, and of the empty
    left block; 25 frames each (225 samples)."""
    d = tmp_path_factory.mktemp("samples")
    out = {}
    for colour in ("green", "purple"):
        clip = d / f"held_{colour}.mp4"
        r = _run("synth", "-o", clip, "--scene", "clean", "--motion", "0", "--fast-moves", "0",
                 "--frames", "30", "--colour", colour, "--seed", "7")
        assert r.exit_code == 0, r.output
        for side in ("center", "left") if colour == "green" else ("center",):
            path = d / f"{colour}_{side}.csv"
            r = _run("sample", "--side", side, "--port", f"emu://nicla?video={clip}",
                     "--frames", "25", "-o", path)
            assert r.exit_code == 0, r.output
            out[f"{colour}_{side}"] = (path, r)
    few = d / "few.csv"
    green = out["green_center"][0].read_text().splitlines()
    few.write_text("\n".join(green[:1 + 9 * 3]) + "\n")  # its first 3 frames
    out["few"] = (few, None)
    return out


def _fit(cli, tmp_path, *paths, strict=False):
    out = tmp_path / "fit.toml"
    r = cli("fit", *paths, "-o", out, "--json", *(["--strict"] if strict else []))
    warnings = [line for line in r.stderr.splitlines() if line.startswith("balloon: warning:")]
    return r, warnings, out


def test_a_good_sample_file_gives_no_warning(cli, tmp_path, files):
    r, warnings, out = _fit(cli, tmp_path, files["green_center"][0])
    assert r.exit_code == 0 and warnings == [] and json.loads(r.stdout)["warnings"] == []
    r, warnings, _ = _fit(cli, tmp_path, files["purple_center"][0])
    assert r.exit_code == 0 and warnings == []


@pytest.mark.shared_data
def test_the_seed_samples_and_the_labelled_frames_give_no_warning(cli, tmp_path, shared_data):
    r, warnings, _ = _fit(cli, tmp_path, shared_data / "samples" / "green_center.txt")
    assert r.exit_code == 0 and warnings == []
    assert json.loads(r.stdout)["frames"] == 11274 // 9
    boxes = Path(__file__).resolve().parents[1] / "data" / "nicla_boxes.csv"
    for label in ("green", "purple"):
        r = cli("fit", "--frames", shared_data / "nicla_frames", "--boxes", boxes, "--label",
                label, "-o", tmp_path / f"{label}.toml", "--json")
        assert r.exit_code == 0 and "warning" not in r.stderr, r.stderr


def test_samples_of_the_empty_block_warn_grey(cli, tmp_path, files):
    r, warnings, out = _fit(cli, tmp_path, files["green_left"][0])
    assert r.exit_code == 0 and out.exists()
    assert len(warnings) == 1 and warnings[0].startswith(
        "balloon: warning: the model passes or sits near neutral grey (a = b = 0)")
    assert "balloon sample --side" in warnings[0]
    assert [w["code"] for w in json.loads(r.stdout)["warnings"]] == ["grey"]


def test_two_balloon_colours_in_one_fit_warn_two_clusters(cli, tmp_path, files):
    r, warnings, _ = _fit(cli, tmp_path, files["green_center"][0], files["purple_center"][0])
    codes = [w["code"] for w in json.loads(r.stdout)["warnings"]]
    assert r.exit_code == 0 and "modes" in codes
    line = next(w for w in warnings if "two separate clusters" in w)
    assert "fit each colour from its own samples" in line


def test_too_few_frames_warn(cli, tmp_path, files):
    r, warnings, _ = _fit(cli, tmp_path, files["few"][0])
    assert r.exit_code == 0
    assert [w["code"] for w in json.loads(r.stdout)["warnings"]] == ["few"]
    assert "only 27 samples from 3 frames" in warnings[0] and "--duration" in warnings[0]


def test_strict_turns_a_warning_into_an_error_and_writes_nothing(cli, tmp_path, files):
    r, _, out = _fit(cli, tmp_path, files["green_left"][0], strict=True)
    assert r.exit_code == 1 and not out.exists()
    assert r.stderr.strip().splitlines()[-1].startswith(
        "balloon: error: --strict: the model passes or sits near neutral grey")
    r, _, out = _fit(cli, tmp_path, files["green_center"][0], strict=True)
    assert r.exit_code == 0 and out.exists()


def test_sample_warns_live_when_the_block_stays_neutral(files):
    _, left = files["green_left"]
    _, centre = files["green_center"]
    assert "near neutral grey" in left.stderr and "put the balloon so it fills" in left.stderr
    assert "near neutral grey" not in centre.stderr


def test_two_modes_on_known_shapes():
    rng = np.random.default_rng(0)
    one = rng.multivariate_normal([-10, 14], [[30, -20], [-20, 50]], 3000)
    assert not checks.two_modes(one).separated
    assert not checks.two_modes(np.round(one)).separated             # integer means
    stretched = np.c_[rng.uniform(-30, 0, 3000), rng.normal(10, 2, 3000)]
    assert not checks.two_modes(stretched).separated
    two = np.vstack([rng.normal([-25, 20], 3, (900, 2)), rng.normal([20, -25], 3, (100, 2))])
    m = checks.two_modes(two)
    assert m.separated and sorted(round(s, 1) for s in m.shares) == [0.1, 0.9]
    close = np.vstack([rng.normal([0, 0], 3, (500, 2)), rng.normal([6, 0], 3, (500, 2))])
    assert not checks.two_modes(close).separated                     # overlapping
    assert checks.two_modes(np.zeros((3, 2))) is None


def test_grey_check_reads_the_detector_rule():
    p = P.Profile.new("x")
    near = p.with_colour(P.Colour(mean=(-4.0, 5.0), covariance=((1.0, 0.0), (0.0, 1.0))))
    wide = p.with_colour(P.Colour(mean=(-20.0, 15.0), covariance=((400.0, 0.0), (0.0, 400.0))))
    green = p.with_colour(P.Colour(mean=(-23.0, 15.0), covariance=((34.0, -32.0),
                                                                   (-32.0, 55.0))))
    from balloon_cli.pipeline import params_from_profile

    assert checks.passes_grey(params_from_profile(near))    # centred near grey
    assert checks.passes_grey(params_from_profile(wide))    # its contour holds (0, 0)
    assert not checks.passes_grey(params_from_profile(green))
