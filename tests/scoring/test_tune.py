"""`balloon tune`: search space parsing, the held-out split, process pool, Dask and the CLI."""

from __future__ import annotations

import csv
import socket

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
    one = tune.tune([frames], [boxes], base, space=space, trials=6, workers=1, seed=2,
                    split="interleaved")
    assert one.executor == "in process" and len(one.trials) == 7
    assert one.base.index == 0 and one.base.params == {}
    assert one.base.train.frames == 4 and one.base.held.frames == 2
    # the base is known to be poor here (it locks onto the white patch in every tuning frame),
    # so the search must find a strictly better trial, not merely keep the base
    assert (one.base.train.hits, one.base.train.false_locks) == (0, 4)
    assert one.best.index != 0 and one.best.value > one.base.value
    assert one.best.held.hits > one.base.held.hits
    assert one.best.train.hits == 4 and one.best.train.false_locks == 0
    pooled = tune.tune([frames], [boxes], base, space=space, trials=6, workers=2, seed=2,
                       split="interleaved", output=tmp_path / "best.toml",
                       table=tmp_path / "t.csv",
                       plot=tmp_path / "s.png")
    assert pooled.executor.startswith("process pool")
    assert [(t.train, t.held) for t in pooled.trials] == [(t.train, t.held) for t in one.trials]
    assert P.load(tmp_path / "best.toml") == pooled.profile
    rows = list(csv.DictReader((tmp_path / "t.csv").read_text().splitlines()))
    assert len(rows) == 7 and {"train_hits", "held_hits", "held_false_locks"} <= set(rows[0])
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


@pytest.fixture(scope="module")
def dask_cluster():
    """A small local Dask cluster of worker processes, so every trial and the scattered data
    cross a process boundary (pickling), as on a real cluster."""
    import distributed  # the test extra installs dask[distributed]: import it plainly

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  protocol="tcp", dashboard_address=None) as cluster:
        yield cluster


def test_tune_on_a_dask_local_cluster(stills, base, dask_cluster):
    frames, boxes = stills
    report = tune.tune([frames], [boxes], base, space=["sensitivity=1:4", "bg_weight=0:3"],
                       trials=3, dask_address=dask_cluster.scheduler_address, seed=2,
                       split="interleaved")
    local = tune.tune([frames], [boxes], base, space=["sensitivity=1:4", "bg_weight=0:3"],
                      trials=3, workers=1, seed=2, split="interleaved")
    assert report.executor == f"dask {dask_cluster.scheduler_address}"
    assert [t.index for t in report.trials] == [0, 1, 2, 3]
    assert [(t.params, t.train, t.held) for t in report.trials] == \
        [(t.params, t.train, t.held) for t in local.trials]


def test_cli_tune_on_dask(cli, stills, base, tmp_path, monkeypatch, dask_cluster):
    import json

    monkeypatch.chdir(tmp_path)
    frames, boxes = stills
    P.dump(base, tmp_path / "base.toml")
    r = cli("tune", frames, "--truth", boxes, "--profile", tmp_path / "base.toml",
            "--space", "sensitivity=1:4", "--trials", "2", "--split", "interleaved", "--json",
            "--dask", dask_cluster.scheduler_address, "-o", tmp_path / "d.toml")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    local = tune.tune([frames], [boxes], base, space=["sensitivity=1:4"], trials=2, workers=1,
                      split="interleaved")
    assert got["executor"] == f"dask {dask_cluster.scheduler_address}" and got["trials"] == 3
    assert got["best"]["index"] == local.best.index
    assert got["profile"] == str(tmp_path / "d.toml") and (tmp_path / "d.toml").exists()


def test_cli_tune_with_an_unreachable_dask_scheduler(cli, stills, base, tmp_path,
                                                     monkeypatch):
    # tune connects with a fixed 10 s timeout (no option shortens it): this test passes the
    # real distributed.Client a 0.5 s one, so it still meets a real failed connection, fast
    import distributed

    real_client = distributed.Client
    monkeypatch.setattr(distributed, "Client",
                        lambda address, timeout=None, **kw: real_client(address, timeout="0.5s",
                                                                        **kw))
    monkeypatch.chdir(tmp_path)
    frames, boxes = stills
    P.dump(base, tmp_path / "base.toml")
    with socket.socket() as s:  # a port that nothing listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    r = cli("tune", frames, "--truth", boxes, "--profile", tmp_path / "base.toml",
            "--trials", "2", "--split", "interleaved", "--dask", address,
            "-o", tmp_path / "d.toml")
    assert r.exit_code == 1 and r.exception is None
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"balloon: error: cannot reach the Dask scheduler at {address}")
    assert not (tmp_path / "d.toml").exists()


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
            "--workers", "1", "--objective", "auc", "--table", tmp_path / "t.csv",
            "--split", "interleaved")
    assert r.exit_code == 0, r.stderr
    assert "held hits" in r.stdout and "(base)" in r.stdout
    assert "not a test of generalisation" in r.stdout
    tuned = P.load(tmp_path / "profiles" / "base-tuned.toml")
    assert tuned.name == "base-tuned"


def _grey_frame():
    import numpy as np

    return np.full((240, 320, 3), (110, 110, 110), np.uint8)


@pytest.fixture
def two_scenes(tmp_path):
    """Six stills in two scenes by their numbers (0001-0003 and 0041-0043): a green disc
    (boxed) and a white patch on grey."""
    import cv2

    frames = tmp_path / "scenes"
    frames.mkdir()
    rows = ["file,label,x,y,w,h"]
    for k, (n, x, y) in enumerate([(1, 80, 90), (2, 200, 150), (3, 150, 110), (41, 240, 80),
                                   (42, 100, 170), (43, 180, 60)]):
        f = _grey_frame()
        cv2.rectangle(f, (10 + 20 * k, 10), (90 + 20 * k, 60), (235, 240, 238), -1)
        cv2.circle(f, (x, y), 34, (60, 170, 40), -1)
        cv2.imwrite(str(frames / f"image_{n:04d}.png"), f)
        rows.append(f"image_{n:04d}.png,green,{x - 34},{y - 34},68,68")
    boxes = tmp_path / "scenes.csv"
    boxes.write_text("\n".join(rows) + "\n")
    return frames, boxes


def test_scene_split_tunes_on_the_other_scenes_and_scores_the_one_left_out(two_scenes, base):
    import numpy as np

    from balloon_cli.colour.frames import cell_samples
    from balloon_cli.scoring.stills import score_stills

    frames, boxes = two_scenes
    space = ["sensitivity=1:4", "bg_weight=0:3", "epsilon=0.2:20"]
    report = tune.tune([frames], [boxes], base, space=space, trials=4, workers=1, seed=3)
    assert report.split == "scene"
    assert [f.scene for f in report.folds] == ["0001-0003", "0041-0043"]
    data = tune.load_dataset([frames], [boxes], base, split="scene")
    everything = data.stills[0].train
    assert len(everything) == 6 and data.stills[0].held == ()
    for f in report.folds:
        d = tune.fold(data, f.scene)
        (st,) = d.stills
        assert {x.name for x in st.held} == {x.name for x in everything
                                             if data.stills[0].scene_of[x.name] == f.scene}
        assert len(st.held) == 3 and len(st.train) == 3
        # the colour model of the fold is fitted from the other scene's cells alone
        assert np.array_equal(d.positive, cell_samples(st.train, base).positive)
        # its held-out score is the best tuning trial's profile on the scene left out
        again = score_stills(st.held, tune.trial_profile(d, f.best.params))
        assert (f.best.held.hits, f.best.held.false_locks, f.best.held.misses) == \
            (again.hits, again.false_locks, again.misses)
        assert f.best.train.frames == 3 and f.base.held.frames == 3
    assert report.held_best == report.folds[0].best.held + report.folds[1].best.held
    # tuning helps here: the base locks onto the white patch
    assert (report.held_base.hits, report.held_base.false_locks) == (1, 5)
    assert (report.held_best.hits, report.held_best.false_locks) == (6, 0)
    # the profile written is the best of the search on every scene (no held-out frames)
    assert len(report.trials) == 5 and report.best.held.frames == 0
    assert report.refused is None


def test_a_refitted_colour_gets_the_folds_own_l_ceiling(two_scenes, base):
    """A base whose colour has an L ceiling: every fold's refitted colour gets the ceiling
    of its own tuning frames' boxes, never one fitted on the scene left out; a base without
    one stays without."""
    import dataclasses

    from balloon_cli.colour.frames import l_mean_ceiling

    frames, boxes = two_scenes
    lit = base.with_colour(dataclasses.replace(base.require_colour(), l_mean_max=99))
    data = tune.load_dataset([frames], [boxes], lit, split="scene")
    assert data.ceiling == l_mean_ceiling(data.stills[0].train, lit)
    # the scenes' boxes differ in brightness (the white patch reaches into some): the
    # folds' ceilings differ too, so a fold given the other's would be seen
    assert len({tune.fold(data, s).ceiling for s in data.scene_names()}) == 2
    for scene in data.scene_names():
        d = tune.fold(data, scene)
        assert d.ceiling == l_mean_ceiling(d.stills[0].train, lit)
        prof = tune.trial_profile(d, {"epsilon": 1.0})
        assert prof.require_colour().l_mean_max == d.ceiling
        assert tune.trial_profile(d, {"sensitivity": 2.0}).require_colour().l_mean_max == 99
    plain = tune.load_dataset([frames], [boxes], base, split="scene")
    assert plain.ceiling == 0
    assert tune.trial_profile(plain, {"epsilon": 1.0}).require_colour().l_mean_max == 0


def test_a_base_fitted_from_these_boxes_is_refitted_per_fold_too(cli, two_scenes, base,
                                                                  tmp_path, monkeypatch):
    """A base whose colour was fitted from the very boxes being tuned on (its sources hold
    the boxes file's sha256): trial 0 refits it from the tuning scenes as every trial does,
    so its held-out score is out of sample, and equals `fit --check-scenes` of that fit. A
    base fitted elsewhere (no such source) is scored as it is."""
    import json

    monkeypatch.chdir(tmp_path)
    frames, boxes = two_scenes
    r = cli("fit", "--frames", frames, "--boxes", boxes, "--background-weight", "2",
            "--check-scenes", "-o", "fitted", "--json")
    assert r.exit_code == 0, r.stderr
    checked = json.loads(r.stdout)["scenes"]
    fitted = P.load(tmp_path / "profiles" / "fitted.toml")
    data = tune.load_dataset([frames], [boxes], fitted, split="scene")
    assert data.refit_base
    report = tune.tune([frames], [boxes], fitted, space=["sensitivity=1:4"], trials=2,
                       workers=1, seed=3)
    for fold, want in zip(report.folds, checked["scenes"]):
        held = fold.base.held
        assert fold.scene == want["scene"]
        assert (held.hits, held.false_locks, held.misses) == (
            want["held"]["hits"], want["held"]["false_locks"], want["held"]["misses"])
        d = tune.fold(data, fold.scene)
        assert tune.trial_profile(d, {}).require_colour() != fitted.require_colour()
    # the hand-made base of the other tests was fitted from no boxes: kept as it is
    other = tune.load_dataset([frames], [boxes], base, split="scene")
    assert not other.refit_base
    assert tune.trial_profile(tune.fold(other, "0001-0003"), {}).require_colour() == \
        base.require_colour()


def test_scene_split_needs_two_scenes(stills, base):
    frames, boxes = stills
    with pytest.raises(tune.TuneError, match="--split scene needs at least two scenes; the "
                                             "labels hold 1 \\(0001-0006\\)"):
        tune.tune([frames], [boxes], base, trials=0, workers=1)


@pytest.fixture
def misleading(tmp_path):
    """Tuning frames show a green disc; the held-out frames (every 3rd) show a yellow-green
    one (boxed) beside a big unboxed square of the tuning frames' green. The base profile
    is centred on the yellow-green: it misses every tuning frame but hits every held-out
    one; a model refitted from the tuning frames hits those and locks onto the square."""
    import cv2

    frames = tmp_path / "misleading"
    frames.mkdir()
    rows = ["file,label,x,y,w,h"]
    for i in range(6):
        f = _grey_frame()
        x, y = 80 + 20 * i, 120
        if i % 3 == 2:
            cv2.circle(f, (x, y), 30, (150, 200, 60), -1)            # A/B about (-53, 17)
            cv2.rectangle(f, (190, 40), (290, 140), (60, 170, 40), -1)
        else:
            cv2.circle(f, (x, y), 30, (60, 170, 40), -1)             # A/B about (-70, 49)
        cv2.imwrite(str(frames / f"image_{i + 1:04d}.png"), f)
        rows.append(f"image_{i + 1:04d}.png,green,{x - 30},{y - 30},60,60")
    boxes = tmp_path / "misleading.csv"
    boxes.write_text("\n".join(rows) + "\n")
    good = P.Profile.new("good").with_colour(
        P.Colour(mean=(-53.0, 17.0), covariance=((9.0, 0.0), (0.0, 9.0))))
    return frames, boxes, good


def test_a_tuned_profile_worse_on_held_out_frames_is_not_written(misleading, tmp_path):
    frames, boxes, good = misleading
    kw = dict(space=["epsilon=0.2:0.3"], trials=2, workers=1, split="interleaved")
    report = tune.tune([frames], [boxes], good, output=tmp_path / "t.toml", **kw)
    assert (report.base.train.hits, report.base.held.hits) == (0, 2)
    assert (report.best.train.hits, report.best.held.false_locks) == (4, 2)
    assert report.refused == ("the tuned profile scores -4 on the held-out frames, below the "
                              "base profile's 2: not written (--force writes it anyway)")
    assert report.profile_path is None and not (tmp_path / "t.toml").exists()
    forced = tune.tune([frames], [boxes], good, output=tmp_path / "t.toml", force=True, **kw)
    assert forced.refused is None and P.load(tmp_path / "t.toml") == forced.profile


def test_cli_tune_by_scene_and_the_guard(cli, two_scenes, misleading, base, tmp_path,
                                         monkeypatch):
    import json

    monkeypatch.chdir(tmp_path)
    frames, boxes = two_scenes
    P.dump(base, tmp_path / "base.toml")
    r = cli("tune", frames, "--truth", boxes, "--profile", tmp_path / "base.toml",
            "--space", "bg_weight=0:3", "--space", "epsilon=0.2:20", "--trials", "3",
            "--workers", "1", "-o", tmp_path / "scene.toml")
    assert r.exit_code == 0, r.stderr
    assert "leave one scene out" in r.stdout and "0041-0043" in r.stdout
    assert "all scenes" in r.stdout and (tmp_path / "scene.toml").exists()
    r = cli("tune", frames, "--truth", boxes, "--profile", tmp_path / "base.toml",
            "--space", "bg_weight=0:3", "--trials", "2", "--workers", "1",
            "-o", tmp_path / "scene3.toml", "--table", tmp_path / "t.csv")
    rows = list(csv.DictReader((tmp_path / "t.csv").read_text().splitlines()))
    # 3 trials per scene left out, then the 3 of the search on every scene (no held scene)
    assert [row["held_scene"] for row in rows] == ["0001-0003"] * 3 + ["0041-0043"] * 3 + [""] * 3
    r = cli("tune", frames, "--truth", boxes, "--profile", tmp_path / "base.toml",
            "--space", "bg_weight=0:3", "--trials", "1", "--workers", "1", "--json",
            "-o", tmp_path / "scene2.toml")
    got = json.loads(r.stdout)
    assert got["split"] == "scene" and got["generalisation_test"] is True
    assert [f["scene"] for f in got["folds"]] == ["0001-0003", "0041-0043"]
    assert got["held_out"]["tuned"]["frames"] == 6
    frames, boxes, good = misleading
    P.dump(good, tmp_path / "good.toml")
    args = ("tune", frames, "--truth", boxes, "--profile", tmp_path / "good.toml", "--space",
            "epsilon=0.2:0.3", "--trials", "2", "--workers", "1", "--split", "interleaved",
            "-o", tmp_path / "bad.toml")
    r = cli(*args)
    assert r.exit_code == 1 and not (tmp_path / "bad.toml").exists()
    assert "base 2 / 0 / 0, tuned 0 / 2 / 0" in r.stdout
    assert r.stderr.strip().splitlines()[-1].startswith(
        "balloon: error: the tuned profile scores -4 on the held-out frames")
    assert cli(*args, "--force").exit_code == 0 and (tmp_path / "bad.toml").exists()


def test_a_search_whose_every_trial_fails_is_an_error(cli, stills, base, tmp_path):
    frames, boxes = stills
    with pytest.raises(tune.TuneError, match="every searched trial failed; the first: "
                                             "detector.decay = .* is invalid"):
        tune.tune([frames], [boxes], base, space=["decay=2:5"], trials=3, workers=1,
                  split="interleaved")
    P.dump(base, tmp_path / "base.toml")
    r = cli("tune", frames, "--truth", boxes, "--profile", tmp_path / "base.toml", "--space",
            "decay=2:5", "--trials", "2", "--workers", "1", "--split", "interleaved",
            "-o", tmp_path / "out.toml")
    assert r.exit_code == 1 and not (tmp_path / "out.toml").exists()
    assert "every searched trial failed" in r.stderr
