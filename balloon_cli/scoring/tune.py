"""`balloon tune`: search detector and colour-model parameters on labelled frames.

Sources are still-frame folders with a boxes file (:mod:`balloon_cli.truth.boxes`, scored with
the still rule of :mod:`balloon_cli.scoring.stills`) or videos with a ground-truth file
(:mod:`balloon_cli.truth.formats`, scored by :func:`balloon_cli.scoring.eval.evaluate`'s
per-frame on-target / false-lock flags). Search: seeded random search over a box of
parameters (:data:`PARAMETERS`); trial 0 is the base profile itself. The colour model is
refitted, per trial, only from the tuning frames' cells; trials are ranked by the objective
on the tuning frames alone, and held-out frames never take part in the choice. A base whose
colour model was fitted from the same boxes has it refitted so in trial 0 too
(:attr:`Dataset.refit_base`): else its held-out score, the guard's yardstick, would be
in-sample.

Two ways to hold frames out (``split``):

- ``scene`` (the default): leave one scene out. Scenes come from the boxes file
  (:func:`balloon_cli.truth.boxes.scenes`: a ``scene`` column, or runs of frame numbers split
  at gaps); each video is a scene of its own. For every scene the whole search runs on the
  other scenes and its best profile is scored on the scene left out: the held-out score is
  what tuning at one venue gives at another. The profile written is then the best of one
  more search on every scene.
- ``interleaved``: every ``holdout_every``-th labelled frame (videos: every
  ``holdout_every``-th block of :data:`VIDEO_BLOCK` frames) is held out. Those frames are
  seconds from tuning frames of the same scene, so this measures interpolation, **not** how
  the profile does on a scene it has not seen.

The guard: a tuned profile whose held-out objective is below the base profile's on the same
frames is not written unless ``force`` (the report says why).

Trials run on a local process pool, or on a Dask cluster (``dask.distributed``) given its
address. Core code: no printing; progress via a callback.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import io
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from balloon_cli import profile as profiles
from balloon_cli.colour.frames import box_l_means, cell_samples, ceiling_of
from balloon_cli.errors import BalloonError
from balloon_cli.fsio import atomic_write_bytes, atomic_write_text
from balloon_cli.scoring.space import (DEFAULT_SPACE, OBJECTIVES, PARAMETERS, SPLITS,
                                       Parameter, TuneError, parse_space)
from balloon_cli.scoring.stills import DEFAULT_REPEATS, score_stills
from balloon_cli.truth.boxes import (DEFAULT_HOLDOUT_EVERY, DEFAULT_LABEL, DEFAULT_SCENE_GAP,
                                     LabelledFrame, scenes,
                                     is_boxes_file, load_boxes, load_frames, split_names)

VIDEO_BLOCK = 10


def sample_space(space: dict[str, tuple[float, float]], n: int, seed: int
                 ) -> list[dict[str, float]]:
    """`n` seeded random points of `space` (log-uniform for log parameters)."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(n):
        pt: dict[str, float] = {}
        for name, (lo, hi) in space.items():
            par = PARAMETERS[name]
            if par.integer:
                pt[name] = int(rng.integers(int(lo), int(hi) + 1))
            elif par.log and lo > 0:
                pt[name] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
            else:
                pt[name] = float(rng.uniform(lo, hi))
        points.append(pt)
    return points


# ------------------------------------------------------------------------- data

@dataclass(frozen=True, eq=False)
class StillSet:
    """One frame folder's labelled stills, split, and each frame's scene."""

    source: str
    train: tuple[LabelledFrame, ...]
    held: tuple[LabelledFrame, ...]
    #: frame key -> its scene name.
    scene_of: dict[str, str] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class VideoSet:
    """One video and its ground truth (loaded in each trial).

    ``part``: ``blocks`` (interleaved: every holdout_every-th block of frames is held out),
    ``train`` (every frame tunes) or ``held`` (every frame is held out).
    """

    source: str
    truth: str
    part: str = "blocks"

    @property
    def scene(self) -> str:
        return f"video {Path(self.source).name}"


@dataclass(frozen=True, eq=False)
class Dataset:
    """Everything a trial needs (picklable: sent once to each worker)."""

    base: profiles.Profile
    stills: tuple[StillSet, ...]
    videos: tuple[VideoSet, ...]
    positive: np.ndarray
    background: np.ndarray
    label: str
    repeats: int
    holdout_every: int
    objective: str
    seed: int
    split: str = "interleaved"
    #: the L ceiling a refitted colour gets: fitted from the tuning frames' boxes when the
    #: base profile's colour has one (``l_mean_max`` > 0), else 0 (off).
    ceiling: int = 0
    #: True when the base's colour model was fitted from these boxes (a boxes file of the
    #: dataset is among its sources): then every trial, trial 0 too, refits it from the
    #: tuning frames only, or its score on held-out frames would be in-sample.
    refit_base: bool = False

    def scene_names(self) -> list[str]:
        """Every scene, in the order first seen (stills, then videos)."""
        names: dict[str, None] = {}
        for st in self.stills:
            for fr in st.train + st.held:
                names.setdefault(st.scene_of.get(fr.name, st.source), None)
        for v in self.videos:
            names.setdefault(v.scene, None)
        return list(names)


def _cells(frames: Sequence[LabelledFrame], base: profiles.Profile, label: str
           ) -> tuple[np.ndarray, np.ndarray]:
    if not frames:
        return np.empty((0, 2)), np.empty((0, 2))
    cells = cell_samples(frames, base, label=label)
    return cells.positive, cells.background


def _ceiling(frames: Sequence[LabelledFrame], base: profiles.Profile, label: str) -> int:
    """The tuning frames' L ceiling (see :attr:`Dataset.ceiling`)."""
    if base.require_colour().l_mean_max <= 0:
        return 0
    means = box_l_means(frames, base, label=label)
    return ceiling_of(means) if means.size else base.require_colour().l_mean_max


def load_dataset(sources: Sequence[str | os.PathLike[str]],
                 truths: Sequence[str | os.PathLike[str]], base: profiles.Profile, *,
                 label: str = DEFAULT_LABEL, repeats: int = DEFAULT_REPEATS,
                 holdout_every: int = DEFAULT_HOLDOUT_EVERY,
                 objective: str = "hits-2fl", seed: int = 0, split: str = "interleaved",
                 scene_gap: int = DEFAULT_SCENE_GAP) -> Dataset:
    """Pair sources with truth files (one each, or one truth for all) and load the stills.

    With ``split="interleaved"`` the frames are split into tuning and held-out frames here;
    with ``split="scene"`` every frame is a tuning frame and :func:`fold` makes the
    leave-one-scene-out datasets.

    Raises:
        TuneError: a count mismatch, an unknown objective or split; TruthError, VideoError.
    """
    if objective not in OBJECTIVES:
        raise TuneError(f"--objective = {objective!r} is invalid: must be one of "
                        f"{', '.join(OBJECTIVES)}")
    if split not in SPLITS:
        raise TuneError(f"--split = {split!r} is invalid: must be one of {', '.join(SPLITS)}")
    if not sources:
        raise TuneError("no sources to tune on", hint="balloon tune FRAMES_DIR --truth "
                                                      "boxes.csv --profile P")
    if len(truths) not in (1, len(sources)):
        raise TuneError(f"{len(sources)} sources but {len(truths)} --truth files: give one "
                        f"per source, or one for all")
    pairs = list(zip(sources, truths if len(truths) == len(sources) else
                     list(truths) * len(sources)))
    still_pairs = [(s_, t_) for s_, t_ in pairs if is_boxes_file(t_)]
    stills, videos = [], []
    boxes_sha: set[str] = set()
    for src, truth in pairs:
        if is_boxes_file(truth):
            table = load_boxes(truth)
            boxes_sha.add(table.sha256)
            frames = load_frames(src, table)
            groups = scenes(table, scene_gap)
            prefix = f"{Path(os.fspath(src)).name}:" if len(still_pairs) > 1 else ""
            scene_of = {k: prefix + name for name, keys in groups.items() for k in keys}
            if split == "scene":
                train, held = tuple(frames), ()
            else:
                train_n, held_n = split_names(table.names(), holdout_every)
                train = tuple(f for f in frames if f.name in set(train_n))
                held = tuple(f for f in frames if f.name in set(held_n))
            stills.append(StillSet(os.fspath(src), train, held, scene_of))
        else:
            videos.append(VideoSet(os.fspath(src), os.fspath(truth),
                                   "train" if split == "scene" else "blocks"))
    tuning = [f for st in stills for f in st.train]
    pos, bg = _cells(tuning, base, label)
    refit_base = bool(stills) and any(src.sha256 in boxes_sha
                                      for src in base.require_colour().sources)
    return Dataset(base, tuple(stills), tuple(videos), pos, bg, label, repeats, holdout_every,
                   objective, seed, split, _ceiling(tuning, base, label), refit_base)


def fold(data: Dataset, scene: str) -> Dataset:
    """The leave-one-scene-out dataset that holds out `scene` and tunes on every other one
    (the colour model's cells come from the other scenes only)."""
    stills = []
    for st in data.stills:
        every = st.train + st.held
        stills.append(StillSet(
            st.source, tuple(f for f in every if st.scene_of.get(f.name) != scene),
            tuple(f for f in every if st.scene_of.get(f.name) == scene), st.scene_of))
    videos = tuple(dataclasses.replace(v, part="held" if v.scene == scene else "train")
                   for v in data.videos)
    tuning = [f for st in stills for f in st.train]
    pos, bg = _cells(tuning, data.base, data.label)
    return dataclasses.replace(data, stills=tuple(stills), videos=videos, positive=pos,
                               background=bg, ceiling=_ceiling(tuning, data.base, data.label))


# ------------------------------------------------------------------------- one trial

@dataclass(frozen=True)
class Score:
    """Hits, false locks and success AUC over some frames."""

    frames: int = 0
    hits: int = 0
    false_locks: int = 0
    auc: float = 0.0
    #: frames with a target where nothing was chosen.
    misses: int = 0

    def objective(self, name: str) -> float:
        return self.auc if name == "auc" else float(self.hits - 2 * self.false_locks)

    def __add__(self, other: Score) -> Score:
        n = self.frames + other.frames
        auc = (self.auc * self.frames + other.auc * other.frames) / n if n else 0.0
        return Score(n, self.hits + other.hits, self.false_locks + other.false_locks, auc,
                     self.misses + other.misses)


@dataclass(frozen=True)
class Trial:
    """One evaluated point: its parameters, train and held-out scores (or the error)."""

    index: int
    params: dict[str, float]
    train: Score
    held: Score
    objective: str
    error: str | None = None

    @property
    def value(self) -> float:
        """The tuning-frame objective (what the search maximises; -inf for failed trials)."""
        return -math.inf if self.error else self.train.objective(self.objective)

    @property
    def held_value(self) -> float:
        return -math.inf if self.error else self.held.objective(self.objective)


_FIT_CACHE: dict[tuple, Any] = {}


def _mixture(ab: np.ndarray, k: int, seed: int) -> Any:
    from balloon_cli.colour.mixture import fit_mixture

    key = ("fg", k, ab.shape, hash(ab.tobytes()), seed)
    if key not in _FIT_CACHE:
        _FIT_CACHE[key] = fit_mixture(ab, k, seed=seed)
    return _FIT_CACHE[key]


def _background(ab: np.ndarray, seed: int) -> Any:
    from balloon_cli.colour.mixture import fit_background

    key = ("bg", ab.shape, hash(ab.tobytes()), seed)
    if key not in _FIT_CACHE:
        _FIT_CACHE[key] = fit_background(ab, weight=1.0, k=1, seed=seed)
    return _FIT_CACHE[key]


def trial_profile(data: Dataset, point: dict[str, float]) -> profiles.Profile:
    """The base profile with `point` applied; the colour model is refitted from the tuning
    frames' cells (with their L ceiling, :attr:`Dataset.ceiling`) when the dataset has still
    frames and the point names ``components``, ``epsilon`` or ``bg_weight``, or the base's
    model was fitted from these boxes (:attr:`Dataset.refit_base`: then always, with the
    base's own values for what the point does not set)."""
    from balloon_cli.colour.mixture import mixture_colour, with_background_weight

    base = data.base
    det_changes = {k: v for k, v in point.items() if PARAMETERS[k].section == "detector"}
    if "aspect_min" in det_changes or "aspect_max" in det_changes:
        lo = det_changes.get("aspect_min", base.detector.aspect_min)
        hi = det_changes.get("aspect_max", base.detector.aspect_max)
        det_changes["aspect_min"], det_changes["aspect_max"] = min(lo, hi), max(lo, hi)
    colour = base.require_colour()
    refit = bool({"components", "epsilon", "bg_weight"} & set(point)) or data.refit_base
    if refit and data.positive.shape[0] >= 3:
        k = int(point.get("components", max(1, len(colour.components))))
        eps = float(point.get("epsilon", colour.epsilon))
        weight = float(point.get("bg_weight", colour.background.weight
                                 if colour.background else 0.0))
        bg = None
        if weight > 0 and data.background.shape[0] >= 3:
            k = min(k, profiles.MAX_TOTAL_COMPONENTS - 1)
            bg = dataclasses.replace(_background(data.background, data.seed), weight=weight)
        colour = dataclasses.replace(
            mixture_colour(data.positive, _mixture(data.positive, k, data.seed),
                           epsilon=eps, background=bg), l_mean_max=data.ceiling)
    elif refit and not data.refit_base:  # no frames to refit from: what applies
        if "epsilon" in point:
            colour = dataclasses.replace(colour, epsilon=float(point["epsilon"]))
        if "bg_weight" in point:
            colour = with_background_weight(colour, float(point["bg_weight"]))
    return dataclasses.replace(base.with_colour(colour),
                               detector=dataclasses.replace(base.detector, **det_changes))


def _still_score(frames: Sequence[LabelledFrame], prof: profiles.Profile,
                 data: Dataset) -> Score:
    if not frames:
        return Score()
    s = score_stills(frames, prof, label=data.label, repeats=data.repeats)
    return Score(s.frames, s.hits, s.false_locks, s.auc, s.misses)


def _video_scores(video: VideoSet, prof: profiles.Profile, data: Dataset) -> tuple[Score, Score]:
    from balloon_cli.scoring.eval import evaluate

    report = evaluate(video.source, prof, truth=video.truth)
    pf = report.scores.per_frame  # type: ignore[union-attr]
    if video.part == "blocks" and data.holdout_every > 0:
        held = (pf.frame // VIDEO_BLOCK) % data.holdout_every == data.holdout_every - 1
    else:
        held = np.full(pf.frame.shape, video.part == "held", dtype=bool)
    missed = pf.visible & ~pf.on_target & ~pf.false_lock
    out = []
    for mask in (~held, held):
        iou = np.nan_to_num(pf.iou[mask], nan=0.0)
        out.append(Score(int(mask.sum()), int(pf.on_target[mask].sum()),
                         int(pf.false_lock[mask].sum()), float(iou.mean()) if mask.any()
                         else 0.0, int(missed[mask].sum())))
    return out[0], out[1]


def run_trial(index: int, point: dict[str, float], data: Dataset) -> Trial:
    """Evaluate one point on the tuning and the held-out frames."""
    try:
        prof = trial_profile(data, point)
        train, held = Score(), Score()
        for st in data.stills:
            train = train + _still_score(st.train, prof, data)
            held = held + _still_score(st.held, prof, data)
        for v in data.videos:
            t, h = _video_scores(v, prof, data)
            train, held = train + t, held + h
        return Trial(index, dict(point), train, held, data.objective)
    except (BalloonError, ValueError) as exc:
        return Trial(index, dict(point), Score(), Score(), data.objective, error=str(exc))


_WORKER_DATA: Dataset | None = None


def _init_worker(data: Dataset) -> None:
    global _WORKER_DATA
    _WORKER_DATA = data


def _pool_trial(args: tuple[int, dict[str, float]]) -> Trial:
    assert _WORKER_DATA is not None
    return run_trial(args[0], args[1], _WORKER_DATA)


# ------------------------------------------------------------------------- the search

@dataclass(frozen=True)
class Fold:
    """One scene left out: the base profile and the best of the search on the other scenes,
    both scored on that scene (``held``) and on the scenes searched (``train``)."""

    scene: str
    base: Trial
    best: Trial


def _trial_dict(x: Trial) -> dict[str, Any]:
    return {"index": x.index, "params": x.params, "train": dataclasses.asdict(x.train),
            "held": dataclasses.asdict(x.held), "value": x.value,
            "held_value": x.held_value, "error": x.error}


@dataclass(frozen=True, eq=False)
class TuneReport:
    """What `balloon tune` did.

    Attributes:
        trials: every trial of the search whose best is written, in index order (trial 0:
            the base profile's own values). With ``split="scene"`` that search runs on every
            scene, so its trials have no held-out frames; the held-out scores are the folds'.
        best: the trial with the best tuning-frame objective (ties: fewer false locks, then
            the higher tuning-frame success AUC, then the lower index); held-out frames
            never take part in the choice.
        folds: leave-one-scene-out results, one per scene (``split="scene"``), else ().
        held_base, held_best: the base profile's and the tuned profiles' held-out scores
            (pooled over the folds with ``split="scene"``).
        refused: why the profile was not written (held-out score below the base's), or None.
        profile: the best profile; profile_path where it was written (or None).
    """

    trials: tuple[Trial, ...]
    best: Trial
    base: Trial
    profile: profiles.Profile
    objective: str
    space: dict[str, tuple[float, float]]
    executor: str
    split: str = "interleaved"
    folds: tuple[Fold, ...] = ()
    held_base: Score = Score()
    held_best: Score = Score()
    refused: str | None = None
    profile_path: Path | None = None
    table_path: Path | None = None
    plot_path: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"objective": self.objective, "executor": self.executor, "split": self.split,
                "generalisation_test": self.split == "scene",
                "space": {k: list(v) for k, v in self.space.items()},
                "base": _trial_dict(self.base), "best": _trial_dict(self.best),
                "trials": len(self.trials),
                "folds": [{"scene": f.scene, "base": _trial_dict(f.base),
                           "best": _trial_dict(f.best)} for f in self.folds],
                "held_out": {"base": dataclasses.asdict(self.held_base),
                             "tuned": dataclasses.asdict(self.held_best)},
                "refused": self.refused,
                "profile": str(self.profile_path) if self.profile_path else None,
                "table": str(self.table_path) if self.table_path else None,
                "plot": str(self.plot_path) if self.plot_path else None}


def _rank_key(t: Trial) -> tuple:
    return (t.value, -t.train.false_locks, t.train.auc, -t.index)


def search(data: Dataset, space: dict[str, tuple[float, float]], *, trials: int = 64,
           workers: int | None = None, dask_address: str | None = None,
           progress: Callable[[int, int], None] | None = None) -> tuple[list[Trial], str]:
    """Run trial 0 (the base profile unchanged) and `trials` random points.

    Returns:
        (trials in index order, a description of where they ran).
    """
    points = [{}] + sample_space(space, trials, data.seed)
    jobs = list(enumerate(points))
    done: list[Trial] = []
    if dask_address is not None:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover
            raise TuneError("--dask needs dask.distributed",
                            hint="pip install 'dask[distributed]'") from None
        try:
            client = Client(dask_address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise TuneError(f"cannot reach the Dask scheduler at {dask_address}: {exc}") from None
        with client:
            shared = client.scatter(data, broadcast=True)
            futures = client.map(run_trial, [i for i, _ in jobs], [p for _, p in jobs],
                                 data=shared, pure=False)
            from distributed import as_completed

            for fut in as_completed(futures):
                done.append(fut.result())
                if progress:
                    progress(len(done), len(jobs))
        where = f"dask {dask_address}"
    elif workers == 1:
        for i, p in jobs:
            done.append(run_trial(i, p, data))
            if progress:
                progress(len(done), len(jobs))
        where = "in process"
    else:
        n = workers or max(1, os.cpu_count() or 1)
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(n, mp_context=ctx,
                                                    initializer=_init_worker,
                                                    initargs=(data,)) as pool:
            for trial in pool.map(_pool_trial, jobs, chunksize=max(1, len(jobs) // (4 * n))):
                done.append(trial)
                if progress:
                    progress(len(done), len(jobs))
        where = f"process pool ({n} workers)"
    done.sort(key=lambda t: t.index)
    return done, where


def table_csv(trials: Sequence[Trial], space: dict[str, tuple[float, float]],
              scene: str = "") -> str:
    """One CSV row per trial: parameters, train and held-out hits/false locks/AUC (the
    ``scene`` column names the scene held out, for leave-one-scene-out trials)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(space)
    w.writerow(["held_scene", "trial", *names, "train_frames", "train_hits",
                "train_false_locks", "train_auc", "train_objective", "held_frames", "held_hits",
                "held_false_locks", "held_auc", "held_objective", "error"])
    for t in trials:
        w.writerow([scene, t.index, *[("" if n not in t.params else f"{t.params[n]:.6g}")
                                      for n in names],
                    t.train.frames, t.train.hits, t.train.false_locks, f"{t.train.auc:.4f}",
                    f"{t.value:g}", t.held.frames, t.held.hits, t.held.false_locks,
                    f"{t.held.auc:.4f}", f"{t.held_value:g}", t.error or ""])
    return buf.getvalue()


#: How the plot names each objective.
_OBJECTIVE_TEXT = {"hits-2fl": "hits − 2 × false locks", "auc": "success AUC"}


def search_png(series: Sequence[tuple[str, Sequence[Trial]]], objective: str,
               title: str, profile: str | None = None) -> bytes:
    """Tuning vs held-out objective of every trial, one colour per series (a scene left
    out, or the interleaved split); each series' best circled, its base crossed.
    `profile` names the base profile in the title."""
    from matplotlib.lines import Line2D

    from balloon_cli.colour.plot import new_figure

    what = _OBJECTIVE_TEXT.get(objective, objective)
    fig = new_figure((7.2, 6.2))
    ax = fig.add_subplot()
    handles = []
    for name, trials in series:
        ok = [t for t in trials if not t.error]
        if not ok:
            continue
        # trials with the same two scores coincide: one dot, its area the count
        counts: dict[tuple[float, float], int] = {}
        for t in ok:
            counts[(t.value, t.held_value)] = counts.get((t.value, t.held_value), 0) + 1
        dots = ax.scatter([x for x, _ in counts], [y for _, y in counts],
                          s=[14 * n for n in counts.values()], alpha=0.6,
                          label=f"{name} ({len(ok)} trials)")
        handles.append(dots)
        colour = dots.get_facecolor()[0]
        best = max(ok, key=_rank_key)
        ax.scatter([best.value], [best.held_value], s=120, facecolors="none",
                   edgecolors=[colour], linewidths=2)
        if ok[0].index == 0:
            ax.scatter([ok[0].value], [ok[0].held_value], marker="x", s=80, color=[colour])
    handles += [Line2D([], [], ls="none", marker="o", ms=10, mfc="none", mec="0.3", mew=2,
                       label="best trial (chosen on tuning frames only)"),
                Line2D([], [], ls="none", marker="x", ms=8, color="0.3",
                       label="base profile (trial 0, unchanged)")]
    base = f"base profile {profile}: " if profile else ""
    ax.set_title(f"balloon tune, {base}{objective} ({what}) of each trial\n{title}",
                 fontsize=10)
    ax.set_xlabel(f"on the tuning frames: {what} (what the search maximises)")
    ax.set_ylabel(f"on the held-out frames: {what}")
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="best", fontsize=8,
              title="a dot per trial (random parameters);\nlarger: several with equal scores",
              title_fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _best(done: Sequence[Trial]) -> Trial:
    ok = [t for t in done if not t.error]
    if not ok:
        raise TuneError(f"every trial failed; the first: {done[0].error}")
    searched = [t for t in done if t.index != 0]
    if searched and all(t.error for t in searched):
        # only the base profile itself ran: "the best" would be a search that never happened
        raise TuneError(f"every searched trial failed; the first: {searched[0].error}",
                        hint="check the --space ranges against the valid values")
    return max(ok, key=_rank_key)


def _offset(total: Callable[[int, int], None] | None, offset: int, grand: int
            ) -> Callable[[int, int], None] | None:
    """Progress of one search as a part of several: (done + offset, grand total)."""
    if total is None:
        return None
    return lambda done, _n: total(offset + done, grand)


def tune(sources: Sequence[str | os.PathLike[str]], truths: Sequence[str | os.PathLike[str]],
         base: profiles.Profile, *, space: Sequence[str] = (), objective: str = "hits-2fl",
         trials: int = 64, seed: int = 0, split: str = "scene",
         holdout_every: int = DEFAULT_HOLDOUT_EVERY, scene_gap: int = DEFAULT_SCENE_GAP,
         label: str = DEFAULT_LABEL, repeats: int = DEFAULT_REPEATS,
         workers: int | None = None, dask_address: str | None = None,
         output: str | os.PathLike[str] | None = None,
         table: str | os.PathLike[str] | None = None, plot: str | os.PathLike[str] | None = None,
         name: str | None = None, force: bool = False,
         progress: Callable[[int, int], None] | None = None) -> TuneReport:
    """Search the parameters, write the best profile (atomically), the table and the plot.

    With ``split="scene"``, one search per scene left out, then one on every scene (the
    profile written); with ``"interleaved"``, one search. The profile is not written when
    its held-out objective is below the base profile's on the same frames, unless `force`
    (``refused`` in the report says so).

    Raises:
        TuneError, TruthError, VideoError, ProfileError, OutputError.
    """
    box = parse_space(space)
    if trials < 0:
        raise TuneError(f"--trials = {trials} is invalid: must be >= 0")
    data = load_dataset(sources, truths, base, label=label, repeats=repeats,
                        holdout_every=holdout_every, objective=objective, seed=seed,
                        split=split, scene_gap=scene_gap)
    names = data.scene_names() if split == "scene" else []
    if split == "scene" and len(names) < 2:
        raise TuneError(f"--split scene needs at least two scenes; the labels hold "
                        f"{len(names)} ({', '.join(names) or 'none'})",
                        hint="label frames of another scene (or a scene column in the boxes "
                             "file), or use --split interleaved (not a test of generalisation)")
    per = trials + 1
    grand = per * (len(names) + 1)
    folds: list[Fold] = []
    series: list[tuple[str, Sequence[Trial]]] = []
    tables: list[str] = []
    for k, scene in enumerate(names):
        done, _ = search(fold(data, scene), box, trials=trials, workers=workers,
                         dask_address=dask_address,
                         progress=_offset(progress, k * per, grand))
        folds.append(Fold(scene, done[0], _best(done)))
        series.append((f"{scene} held out", done))
        tables.append(table_csv(done, box, scene))
    done, where = search(data, box, trials=trials, workers=workers, dask_address=dask_address,
                         progress=_offset(progress, len(names) * per, grand))
    best = _best(done)
    # the search the profile comes from: on every scene (held_scene empty), or interleaved
    tables.append(table_csv(done, box))
    table_text = tables[0] + "".join(t.split("\n", 1)[1] for t in tables[1:])
    if folds:
        held_base = sum((f.base.held for f in folds), Score())
        held_best = sum((f.best.held for f in folds), Score())
    else:
        held_base, held_best = done[0].held, best.held
        series.append(("interleaved", done))
    refused = None
    if held_base.frames and held_best.objective(objective) < held_base.objective(objective) \
            and not force:
        what = "scenes left out" if folds else "held-out frames"
        refused = (f"the tuned profile scores {held_best.objective(objective):g} on the "
                   f"{what}, below the base profile's {held_base.objective(objective):g}: "
                   f"not written (--force writes it anyway)")
    best_profile = trial_profile(data, best.params)
    if name:
        best_profile = best_profile.renamed(name)
    profile_path = table_path = plot_path = None
    if output is not None and refused is None:
        profile_path = profiles.resolve(output, for_writing=True)
        profiles.dump(best_profile, profile_path)
    if table is not None:
        table_path = Path(table)
        atomic_write_text(table_path, table_text)
    if plot is not None:
        plot_path = Path(plot)
        title = ("leave one scene out: each scene scored by the search on the others"
                 if folds else "interleaved held-out frames (not a test of generalisation)")
        atomic_write_bytes(plot_path, search_png(series, objective, title, base.name))
    return TuneReport(tuple(done), best, done[0], best_profile, objective, box, where, split,
                      tuple(folds), held_base, held_best, refused, profile_path, table_path,
                      plot_path)


__all__ = ["DEFAULT_SPACE", "OBJECTIVES", "PARAMETERS", "SPLITS", "Fold", "Parameter", "Score",
           "Trial", "TuneError", "TuneReport", "fold", "load_dataset", "parse_space",
           "run_trial", "search", "trial_profile", "tune"]
