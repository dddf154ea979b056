"""Issue 7's proof: on held-out real Nicla frames, balloon's tuned model beats the original.

Labels: tests/data/nicla_boxes.csv (37 frames). Split (truth.boxes.split_names,
holdout_every=3): 25 fitting/tuning frames, 12 held-out frames (every 3rd labelled frame, all
three scenes). Rule (scoring.stills): reset, feed the still 3 times, score the blob chosen on
the last step: hit = its centre inside a green box, false lock = chosen and inside none.

"Original" is the seed's algorithm (legacy = true) with its Gaussian fitted from
samples/green_center.txt. "Best" is the point `balloon tune` found on the 25 tuning frames
(96 random trials, seed 0, default space, base = the fixed profile from green_center.txt),
rounded: a 1-component colour model refitted from the tuning frames' green cells with a
background model of their other cells.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli import profile as P
from balloon_cli.colour import gaussian, samples
from balloon_cli.scoring import tune
from balloon_cli.scoring.stills import score_stills

BOXES = Path(__file__).resolve().parent / "data" / "nicla_boxes.csv"
pytestmark = pytest.mark.shared_data
#: `balloon tune` trial 49 of 96, rounded.
BEST = {"sensitivity": 1.5, "decay": 0.68, "near_boost": 2.9, "solidity_min": 0.57,
        "aspect_min": 0.79, "aspect_max": 2.9, "epsilon": 18.5, "components": 1,
        "bg_weight": 2.3}


def _seed_colour(shared: Path) -> P.Colour:
    ab = samples.read_samples(shared / "samples" / "green_center.txt").ab
    fit = gaussian.fit_gaussian(ab, 0.2)
    return P.Colour(mean=tuple(fit.mean), covariance=tuple(map(tuple, fit.covariance)),
                    epsilon=0.2, n_samples=fit.n_samples)


@pytest.fixture(scope="module")
def data(shared_data: Path):
    base = P.Profile.new("green").with_colour(_seed_colour(shared_data))
    return tune.load_dataset([shared_data / "nicla_frames"], [BOXES], base)


def test_split_is_25_tuning_and_12_held_out_frames(data):
    (st,) = data.stills
    assert len(st.train) == 25 and len(st.held) == 12
    assert not {f.name for f in st.train} & {f.name for f in st.held}
    assert {f.name[6:8] for f in st.held} >= {"00", "01"}  # both the 00xx and 01xx scenes


def test_best_beats_the_original_on_held_out_frames(data, shared_data):
    (st,) = data.stills
    original = P.Profile.new("green", legacy=True).with_colour(_seed_colour(shared_data))
    orig = score_stills(st.held, original)
    best_profile = tune.trial_profile(data, BEST)
    best = score_stills(st.held, best_profile)
    # measured: original 9/12 hits, 0 false locks; best 12/12 hits, 0 false locks
    assert (orig.hits, orig.false_locks) == (9, 0), orig.to_dict()
    assert best.hits >= orig.hits + 2 and best.false_locks <= orig.false_locks, best.to_dict()
    assert best.objective() > orig.objective() and best.auc > orig.auc
    # the tuning frames agree (original 18/25, 2 false locks)
    tr_o = score_stills(st.train, original)
    tr_b = score_stills(st.train, best_profile)
    assert tr_b.objective() > tr_o.objective()
    # and the model still runs on the camera within twice the gaussian's per-cell cost
    from balloon_cli.colour.mixture import op_counts
    from balloon_cli.firmware.mainpy import render_main
    from balloon_cli.pipeline import params_from_profile

    assert op_counts(params_from_profile(best_profile)).worst_ratio <= 2.0
    assert "update_confidence_models" in render_main(best_profile)


def test_colour_models_on_held_out_frames(data, shared_data, tmp_path):
    """The comparison table of benchmarks/bench_real_models.py, held-out columns pinned:
    (hits, false locks, misses) of the 12 held-out frames and the worst-case per-cell
    operations over the gaussian's, for each colour model."""
    from balloon_cli.colour.fit import fit_files
    from balloon_cli.colour.mixture import op_counts
    from balloon_cli.pipeline import params_from_profile

    (st,) = data.stills
    profiles_dir = Path(__file__).resolve().parents[1] / "profiles"
    green = shared_data / "samples" / "green_center.txt"
    frames = {"frames": shared_data / "nicla_frames", "boxes": BOXES, "holdout_every": 3}

    def fit(tag, paths=(), **kw):
        return fit_files(list(paths), output=str(tmp_path / f"{tag}.toml"), name="green",
                         **kw)

    mix_bic = fit("mix", [green], model="mixture")
    mix_bg = fit("mbg", model="mixture", **frames)
    assert mix_bic.mixture.k == 3 and mix_bg.mixture.k == 2  # K chosen by BIC
    models = {
        "original": P.Profile.new("green", legacy=True).with_colour(_seed_colour(shared_data)),
        "default": P.load(profiles_dir / "green.toml"),
        "mixture K=3 (BIC)": mix_bic.profile,
        "mixture K=2": fit("mix2", [green], model="mixture", components=2).profile,
        "gaussian + bg": fit("gbg", model="gaussian", **frames).profile,
        "mixture K=2 (BIC) + bg": mix_bg.profile,
        "tuned": P.load(profiles_dir / "green-tuned.toml"),
    }
    got = {}
    for name, prof in models.items():
        s = score_stills(st.held, prof)
        ratio = op_counts(params_from_profile(prof)).worst_ratio
        got[name] = (s.hits, s.false_locks, s.misses, round(ratio, 2))
    # measured (held-out hits, false locks, misses of 12; ops x the gaussian's worst case)
    assert got == {
        "original": (9, 0, 3, 1.0),
        "default": (9, 0, 3, 1.0),
        "mixture K=3 (BIC)": (4, 7, 1, 1.95),
        "mixture K=2": (9, 0, 3, 1.45),
        "gaussian + bg": (9, 2, 1, 1.5),
        "mixture K=2 (BIC) + bg": (9, 2, 1, 2.0),
        "tuned": (12, 0, 0, 1.5),
    }, got
