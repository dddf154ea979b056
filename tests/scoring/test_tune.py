"""`balloon tune`: search space parsing, the held-out split, process pool, Dask and the CLI."""

from __future__ import annotations

import csv

import pytest

from balloon_cli import profile as P
from balloon_cli.scoring import tune
from balloon_cli.truth.boxes import split_names




@pytest.fixture
def base():
    """A poor starting model: centred on the white wall's colour side of green."""
    return P.Profile.new("base").with_colour(
        P.Colour(mean=(-10.0, 8.0), covariance=((60.0, 0.0), (0.0, 60.0))))


def test_parse_space():
    assert set(tune.parse_space([])) == set(tune.DEFAULT_SPACE)
    assert tune.parse_space(["sensitivity=1.5:3", "components=1:3"]) == {
        "sensitivity": (1.5, 3.0), "components": (1.0, 3.0)}
    with pytest.raises(tune.TuneError, match="unknown parameter 'speed'.*known: sensitivity"):
        tune.parse_space(["speed=1:2"])
    with pytest.raises(tune.TuneError, match="must be NAME=LO:HI"):
        tune.parse_space(["decay=a:b"])
    with pytest.raises(tune.TuneError, match="LO <= HI"):
        tune.parse_space(["decay=0.9:0.1"])
    pts = tune.sample_space(tune.parse_space(["components=1:2", "epsilon=0.2:20"]), 20, 1)
    assert pts == tune.sample_space(tune.parse_space(["components=1:2", "epsilon=0.2:20"]),
                                    20, 1)
    assert {p["components"] for p in pts} == {1, 2}
    assert all(0.2 <= p["epsilon"] <= 20 for p in pts)


def test_split_names_holds_out_every_third():
    names = [f"image_{i:04d}.jpg" for i in (10, 2, 1, 30, 4, 5, 7)]
    train, held = split_names(names, 3)
    assert held == ["image_0004.jpg", "image_0010.jpg"]
    assert sorted(train + held) == sorted(names) and not set(train) & set(held)


def test_tune_improves_on_the_base_and_pool_equals_in_process(stills, base, tmp_path):
    frames, boxes = stills
    space = ["sensitivity=1:4", "bg_weight=0:3", "components=1:2", "epsilon=0.2:20"]
    one = tune.tune([frames], [boxes], base, space=space, trials=6, workers=1, seed=2)
    assert one.executor == "in process" and len(one.trials) == 7
    assert one.base.index == 0 and one.base.params == {}
    assert one.base.train.frames == 4 and one.base.held.frames == 2
    assert one.best.value >= one.base.value
    assert one.best.train.hits == 4 and one.best.train.false_locks == 0
    pooled = tune.tune([frames], [boxes], base, space=space, trials=6, workers=2, seed=2,
                       output=tmp_path / "best.toml", table=tmp_path / "t.csv",
                       plot=tmp_path / "s.png")
    assert pooled.executor.startswith("process pool")
    assert [(t.train, t.held) for t in pooled.trials] == [(t.train, t.held) for t in one.trials]
    assert P.load(tmp_path / "best.toml") == pooled.profile
    rows = list(csv.DictReader((tmp_path / "t.csv").read_text().splitlines()))
    assert len(rows) == 7 and {"train_hits", "held_hits", "held_false_locks"} <= set(rows[0])
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_tune_on_a_dask_local_cluster(stills, base):
    distributed = pytest.importorskip("distributed")
    frames, boxes = stills
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp",
                                  dashboard_address=None) as cluster:
        report = tune.tune([frames], [boxes], base, space=["sensitivity=1:4", "bg_weight=0:3"],
                           trials=3, dask_address=cluster.scheduler_address, seed=2)
    local = tune.tune([frames], [boxes], base, space=["sensitivity=1:4", "bg_weight=0:3"],
                      trials=3, workers=1, seed=2)
    assert report.executor.startswith("dask tcp://")
    assert [t.train for t in report.trials] == [t.train for t in local.trials]


def test_tune_errors(stills, base):
    frames, boxes = stills
    with pytest.raises(tune.TuneError, match="--objective = 'speed' is invalid"):
        tune.tune([frames], [boxes], base, objective="speed", trials=0, workers=1)
    with pytest.raises(tune.TuneError, match="2 sources but 3 --truth files"):
        tune.tune([frames, frames], [boxes] * 3, base, trials=0, workers=1)


def test_cli_tune(cli, stills, base, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    frames, boxes = stills
    P.dump(base, tmp_path / "base.toml")
    r = cli("tune", str(frames), "--truth", boxes, "--profile", str(tmp_path / "base.toml"),
            "--space", "sensitivity=1:4", "--space", "bg_weight=0:3", "--trials", "4",
            "--workers", "1", "--objective", "auc", "--table", tmp_path / "t.csv")
    assert r.exit_code == 0, r.stderr
    assert "held hits" in r.stdout and "(base)" in r.stdout
    tuned = P.load(tmp_path / "profiles" / "base-tuned.toml")
    assert tuned.name == "base-tuned"
