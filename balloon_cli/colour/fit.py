"""Fitting a colour model from sample files into a profile: the core of `balloon fit`."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from balloon_cli import profile as profiles
from balloon_cli.colour.gaussian import GaussianFit, ellipse_axes, fit_gaussian, pass_share
from balloon_cli.colour.samples import SampleSet, read_samples
from balloon_cli.errors import FitError, ProfileError
from balloon_cli.fsio import atomic_write_bytes, atomic_write_text

if TYPE_CHECKING:
    from balloon_cli.colour.checks import FitWarning

DEFAULT_EPSILON = 0.2
#: Larger A/B magnitudes are not samples of a colour (the camera's means are -128..127); they
#: would only overflow the covariance.
AB_LIMIT = 256.0
DEFAULT_BACKGROUND_WEIGHT = 1.0


@dataclass(frozen=True, eq=False)
class FitReport:
    """What `balloon fit` did.

    Attributes:
        profile_path: the profile written.
        created: True when the profile did not exist before.
        profile: the profile as written.
        fit: the fitted model.
        samples: the samples read.
        threshold: the detector threshold T of the profile.
        pass_share: share of the samples the detector's per-cell decision passes.
        plot_path: the PNG written, or None.
        mixture: the EM fit (``mixture`` model), or None.
        background_samples: how many background samples were fitted.
        background_pass_share: share of them that still pass (lower is better), or None.
        warnings: what :func:`balloon_cli.colour.checks.check_fit` found (empty: none).
        frames: camera frames the samples came from, when known.
    """

    profile_path: Path
    created: bool
    profile: profiles.Profile
    fit: GaussianFit
    samples: SampleSet
    threshold: float
    pass_share: float
    plot_path: Path | None
    mixture: Any = None
    background_samples: int = 0
    background_pass_share: float | None = None
    warnings: tuple[FitWarning, ...] = ()
    frames: int | None = None
    target: str | None = None
    #: the replaced colour model's ``l_mean_max`` (0 when it had none, or it is new).
    previous_l_mean_max: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        major, minor, angle = ellipse_axes(self.fit.model_covariance)
        colour = self.profile.require_colour(self.target)
        return {
            "profile": str(self.profile_path),
            "created": self.created,
            "name": self.profile.name,
            "target": self.target if self.target is not None else self.profile.active_name,
            "targets": list(self.profile.target_names),
            "n_samples": self.fit.n_samples,
            "n_dropped": self.fit.n_dropped,
            "drop_reason": self.fit.drop_reason,
            "lines_skipped": self.samples.lines_skipped,
            "skipped_examples": [list(x) for x in self.samples.skipped_examples],
            "mean": list(colour.mean),
            "covariance": [list(r) for r in colour.covariance],
            "epsilon": colour.epsilon,
            "precision": [list(r) for r in colour.precision],
            "sigma_major": major,
            "sigma_minor": minor,
            "angle_deg": angle,
            "threshold": self.threshold,
            "pass_share": self.pass_share,
            "sources": [{"file": f, "sha256": h} for f, h in self.samples.sources],
            "plot": str(self.plot_path) if self.plot_path else None,
            "model": colour.model,
            "components": [{"weight": k.weight, "mean": list(k.mean),
                            "covariance": [list(r) for r in k.covariance]}
                           for k in colour.components],
            "bic": None if self.mixture is None else
            {str(k): v for k, v in self.mixture.bic.items()},
            "frames": self.frames,
            "l_mean_max": colour.l_mean_max,
            "warnings": [{"code": w.code, "message": w.message} for w in self.warnings],
            "background": None if colour.background is None else {
                "weight": colour.background.weight,
                "n_samples": colour.background.n_samples,
                "components": len(colour.background.components),
                "pass_share": self.background_pass_share},
        }


@dataclass(frozen=True, eq=False)
class Gathered:
    """What a fit reads: the samples, the background samples and where they came from."""

    samples: SampleSet
    background: NDArray[np.float64] | None
    background_sources: tuple[profiles.Source, ...]
    #: camera frames the samples came from, when known (see :func:`count_frames`).
    frames: int | None
    #: the colour's ``l_mean_max`` fitted from the labelled boxes (``l_ceiling``), else None.
    l_mean_max: int | None = None


def count_frames(samples: SampleSet, paths: Sequence[str | os.PathLike[str]]) -> int | None:
    """How many camera frames sample files hold: distinct ``frame`` values of a CSV that has
    the column, or the pairs / 9 of the seed's legacy text (its sampler prints 9 pairs a
    frame); None when a file says neither."""
    total = 0
    for path in paths:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
        head = text.lstrip().split("\n", 1)[0]
        if head.startswith("("):
            total += sum(line.count("(") for line in text.splitlines()) // 9
            continue
        cols = [c.strip().lower() for c in head.split(",")]
        if "frame" not in cols:
            return None
        k = cols.index("frame")
        seen = {row.split(",")[k].strip() for row in text.splitlines()[1:]
                if row.strip() and len(row.split(",")) > k}
        total += len(seen)
    return total if paths else None


def label_cells(frames: Sequence[Any], base: profiles.Profile, label: str) -> Any:
    """The grid-cell samples of labelled frames at `base`'s grid and frame size
    (:func:`balloon_cli.colour.frames.cell_samples`), refusing too few to fit.

    Raises:
        FitError: fewer than 3 cells inside `label` boxes.
    """
    from balloon_cli.colour.frames import cell_samples

    cells = cell_samples(frames, base, label=label)
    if cells.positive.shape[0] < 3:
        raise FitError(f"the {len(frames)} frames have {cells.positive.shape[0]} grid cells "
                       f"inside {label!r} boxes: too few to fit",
                       hint="check --label and the boxes file")
    return cells


def gather(paths: Sequence[str | os.PathLike[str]], base: profiles.Profile, *,
           background: Sequence[str | os.PathLike[str]] = (),
           frames: str | os.PathLike[str] | None = None,
           boxes: str | os.PathLike[str] | None = None, label: str = "green",
           holdout_every: int = 0, l_ceiling: bool = False) -> Gathered:
    """Read the samples: sample files, and/or the grid cells of labelled frames (cells inside
    `label` boxes are positives, cells touching none are background, at `base`'s grid and
    frame size), plus background sample files; with `l_ceiling`, the L ceiling of the
    labelled boxes (:func:`balloon_cli.colour.frames.l_mean_ceiling`).

    Raises:
        SampleError, FitError, TruthError, VideoError.
    """
    bg_ab = None
    bg_sources: list[profiles.Source] = []
    n_frames: int | None = None
    ceiling: int | None = None
    if l_ceiling and frames is None:
        raise FitError("--l-ceiling needs labelled frames",
                       hint="balloon fit --frames DIR --boxes labels.csv --l-ceiling")
    if frames is not None:
        from balloon_cli.truth.boxes import load_boxes, load_frames, split_names

        table = load_boxes(boxes)  # type: ignore[arg-type]
        keep, _ = split_names(table.names(), holdout_every)
        stills = load_frames(frames, table, keep)
        cells = label_cells(stills, base, label)
        if l_ceiling:
            from balloon_cli.colour.frames import l_mean_ceiling

            ceiling = l_mean_ceiling(stills, base, label=label)
        box_src = (Path(os.fspath(boxes)).name, table.sha256)  # type: ignore[arg-type]
        samples = SampleSet(ab=cells.positive, sources=(box_src,), format="frames",
                            lines_skipped=0, skipped_examples=())
        n_frames = len(stills)
        if paths:
            extra = read_samples(paths)
            samples = SampleSet(ab=np.vstack([samples.ab, extra.ab]),
                                sources=samples.sources + extra.sources, format="mixed",
                                lines_skipped=extra.lines_skipped,
                                skipped_examples=extra.skipped_examples)
            more = count_frames(extra, paths)
            n_frames = None if more is None else n_frames + more
        bg_ab = cells.background
        bg_sources.append(profiles.Source(file=box_src[0], sha256=box_src[1]))
    else:
        samples = read_samples(paths)
        n_frames = count_frames(samples, paths)
    if background:
        bgs = read_samples(background)
        bg_ab = bgs.ab if bg_ab is None else np.vstack([bg_ab, bgs.ab])
        bg_sources.extend(profiles.Source(file=f, sha256=h) for f, h in bgs.sources)
    return Gathered(samples, bg_ab, tuple(bg_sources), n_frames, ceiling)


@dataclass(frozen=True, eq=False)
class Fitted:
    """A fitted colour model: the profile's ``[colour]``, the plain Gaussian fit behind it
    and the EM fit of a mixture (else None)."""

    colour: profiles.Colour
    fit: GaussianFit
    mixture: Any = None


def fit_colour(ab: NDArray[np.floating], *, epsilon: float | None = None, robust: bool = False,
               model: str = "gaussian", components: int | None = None,
               background: NDArray[np.floating] | None = None,
               background_weight: float = DEFAULT_BACKGROUND_WEIGHT,
               background_components: int | None = 1, seed: int = 0,
               sources: Sequence[profiles.Source] = (),
               background_sources: Sequence[profiles.Source] = ()) -> Fitted:
    """Fit the colour model of samples `ab` (n, 2), with a background model of `background`
    when given (no I/O).

    Args:
        epsilon: looseness; None means the seed's 0.2. Passing it explicitly also accepts
            identical or collinear samples.
        robust: drop outliers (see :func:`balloon_cli.colour.gaussian.fit_gaussian`;
            gaussian only).
        model: ``gaussian`` (the seed's) or ``mixture`` (EM, see
            :mod:`balloon_cli.colour.mixture`); components: the mixture's K (None: by BIC).
        background_weight, background_components: the background model's suppression
            strength and K (None: by BIC).

    Raises:
        FitError.
    """
    if model not in profiles.COLOUR_MODELS:
        raise FitError(f"--model = {model!r} is invalid: must be one of "
                       f"{', '.join(profiles.COLOUR_MODELS)}")
    ab = np.asarray(ab, dtype=np.float64)
    if ab.size and float(np.abs(ab).max()) > AB_LIMIT:
        worst = float(ab.flat[int(np.abs(ab).argmax())])
        raise FitError(f"a sample value is {worst:g}: LAB A/B values lie within "
                       f"-{AB_LIMIT:g}..{AB_LIMIT:g} (the camera's are -128..127)",
                       hint="these are not A/B samples; check the file's columns")
    eps = DEFAULT_EPSILON if epsilon is None else epsilon
    fit = fit_gaussian(ab, eps, robust=robust and model == "gaussian",
                       allow_singular=epsilon is not None)
    bg_model = None
    mixture = None
    if background is not None and background.shape[0] > 0:
        from balloon_cli.colour.mixture import fit_background

        bg_model = fit_background(background, weight=background_weight,
                                  k=background_components, seed=seed,
                                  sources=list(background_sources))
    if model == "mixture":
        from balloon_cli.colour.mixture import fit_mixture, mixture_colour

        room = profiles.MAX_TOTAL_COMPONENTS - (len(bg_model.components) if bg_model else 0)
        if components is not None and components > room:
            raise FitError(f"--components = {components} is invalid with a "
                           f"{len(bg_model.components) if bg_model else 0}-component "
                           f"background: colour and background components together must be at "
                           f"most {profiles.MAX_TOTAL_COMPONENTS}")
        mixture = fit_mixture(ab[fit.kept], components, max_k=room, seed=seed)
        colour = mixture_colour(ab, mixture, epsilon=eps, sources=tuple(sources),
                                background=bg_model)
        if mixture.k == 1:  # BIC chose one Gaussian: the plain fit, as the gaussian writes it
            colour = dataclasses.replace(colour, mean=_pair(fit.mean),
                                         covariance=_matrix(fit.covariance),
                                         n_samples=fit.n_samples)
    else:
        colour = profiles.Colour(
            mean=_pair(fit.mean), covariance=_matrix(fit.covariance), epsilon=eps,
            n_samples=fit.n_samples, sources=tuple(sources), background=bg_model)
    return Fitted(colour, fit, mixture)


def profile_from_frames(base: profiles.Profile, frames: Sequence[Any], *,
                        label: str = "green", epsilon: float | None = None,
                        background_weight: float = DEFAULT_BACKGROUND_WEIGHT,
                        background_components: int | None = 1, seed: int = 0,
                        sources: Sequence[profiles.Source] = (),
                        l_ceiling: bool = False) -> profiles.Profile:
    """`base` with the colour model fitted from labelled frames, as ``balloon fit --frames
    DIR --boxes FILE`` fits it (cells inside `label` boxes are the colour, cells touching
    none its background; `base`'s grid and frame size), without reading or writing files.

    Args:
        frames: :class:`balloon_cli.truth.boxes.LabelledFrame` objects.
        sources: recorded as the colour's and the background's sources (the boxes file).
        l_ceiling: also set the colour's ``l_mean_max`` from the `label` boxes
            (:func:`balloon_cli.colour.frames.l_mean_ceiling`), as ``--l-ceiling`` does.

    Raises:
        FitError: too few cells inside `label` boxes.
    """
    return base.with_colour(frames_colour(
        frames, base, label=label, l_ceiling=l_ceiling, epsilon=epsilon,
        background_weight=background_weight, background_components=background_components,
        seed=seed, sources=sources, background_sources=sources))


def frames_colour(frames: Sequence[Any], base: profiles.Profile, *, label: str = "green",
                  background: NDArray[np.floating] | None = None, l_ceiling: bool = False,
                  **options: Any) -> profiles.Colour:
    """The colour model ``balloon fit --frames --boxes`` fits from these labelled frames:
    their cells at `base`'s grid (:func:`label_cells`; `background`, sample values of
    ``--background`` files, joins the cells outside the boxes), :func:`fit_colour` with
    `options`, and with `l_ceiling` the boxes' L ceiling. ``balloon fit --check-scenes``
    refits it this way without each scene in turn.

    Raises:
        FitError.
    """
    cells = label_cells(frames, base, label)
    bg = cells.background if background is None else np.vstack([cells.background, background])
    colour = fit_colour(cells.positive, background=bg, **options).colour
    if l_ceiling:
        from balloon_cli.colour.frames import l_mean_ceiling

        colour = dataclasses.replace(colour, l_mean_max=l_mean_ceiling(frames, base,
                                                                       label=label))
    return colour


def fit_target(paths: Sequence[str | os.PathLike[str]], output: str | None, *,
               frames: str | os.PathLike[str] | None = None, label: str = "green") -> Path:
    """The profile file `balloon fit` writes: `output`, else the first sample file's stem
    (with only `frames`: the label), as a ``--profile`` name or path."""
    stem = label if frames is not None and not paths else Path(os.fspath(paths[0])).stem
    return profiles.resolve(output if output else stem, for_writing=True)


def fit_files(paths: Sequence[str | os.PathLike[str]], *, output: str | None = None,
              name: str | None = None, epsilon: float | None = None, robust: bool = False,
              plot: str | os.PathLike[str] | None = None, model: str = "gaussian",
              components: int | None = None,
              background: Sequence[str | os.PathLike[str]] = (),
              background_weight: float = DEFAULT_BACKGROUND_WEIGHT,
              background_components: int | None = 1,
              frames: str | os.PathLike[str] | None = None,
              boxes: str | os.PathLike[str] | None = None, label: str = "green",
              holdout_every: int = 0, seed: int = 0, strict: bool = False,
              target: str | None = None, l_ceiling: bool = False) -> FitReport:
    """Read sample files (or labelled frames), fit a colour model and write it into a profile.

    Steps: :func:`gather` the samples, :func:`fit_colour`, check the fit
    (:func:`balloon_cli.colour.checks.check_fit`), render the profile and plot in memory,
    then write both atomically: nothing is written unless everything succeeds.

    Args:
        paths: sample files (CSV or legacy text); may be empty with `frames`.
        output: ``--profile``-style name or path; default: the first file's stem (with
            `frames`: the label).
        name: the profile's name; default: the existing profile's, else the output's stem.
        plot: write a PNG of the fit here.
        frames, boxes, label, holdout_every: fit from labelled frames (see :func:`gather`;
            holdout_every leaves every n-th labelled frame out, 0 uses all).
        strict: a warning of the checks is an error: nothing is written.
        target: the colour target to add or replace (a profile may hold several, e.g.
            green and purple); None replaces the active one.
        l_ceiling: also set the target's ``l_mean_max`` from the labelled boxes (needs
            `frames`).
        epsilon, robust, model, components, background_weight, background_components, seed:
            see :func:`fit_colour`; background: sample files of what must not match.

    Raises:
        SampleError, FitError, ProfileError, OutputError, TruthError, VideoError.
    """
    if model not in profiles.COLOUR_MODELS:
        raise FitError(f"--model = {model!r} is invalid: must be one of "
                       f"{', '.join(profiles.COLOUR_MODELS)}")
    if (frames is None) != (boxes is None):
        raise FitError("--frames and --boxes go together",
                       hint="balloon fit --frames DIR --boxes labels.csv")
    if frames is None and not paths:
        raise FitError("no sample files", hint="balloon fit SAMPLES.csv, or --frames DIR "
                                               "--boxes labels.csv")
    path = fit_target(paths, output, frames=frames, label=label)
    existing_text: str | None = None
    if path.exists():
        existing = profiles.load(path)  # an invalid profile is reported, never overwritten
        existing_text = path.read_text(encoding="utf-8")
        base = existing.renamed(name) if name else existing
    else:
        base = profiles.Profile.new(name or path.stem)
    previous = 0
    if base.targets and (target is None or target in base.target_names):
        previous = base.require_colour(target).l_mean_max
    got = gather(paths, base, background=background, frames=frames, boxes=boxes, label=label,
                 holdout_every=holdout_every, l_ceiling=l_ceiling)

    samples, bg_ab = got.samples, got.background
    fitted = fit_colour(samples.ab, epsilon=epsilon, robust=robust, model=model,
                        components=components, background=bg_ab,
                        background_weight=background_weight,
                        background_components=background_components, seed=seed,
                        sources=[profiles.Source(file=f, sha256=h) for f, h in samples.sources],
                        background_sources=got.background_sources)
    fit, colour = fitted.fit, fitted.colour
    if got.l_mean_max is not None:
        colour = dataclasses.replace(colour, l_mean_max=got.l_mean_max)
    new = base.with_colour(colour, target)
    threshold = new.detector.threshold
    from balloon_cli.colour.checks import check_fit
    from balloon_cli.colour.mixture import cell_pass
    from balloon_cli.pipeline import params_from_profile

    params = params_from_profile(new, target)
    warnings = check_fit(samples.ab[fit.kept], params, frames=got.frames)
    if strict and warnings:
        raise FitError(f"--strict: {warnings[0].message}"
                       + (f" (and {len(warnings) - 1} more warnings)" if len(warnings) > 1
                          else ""), hint="nothing was written")
    if existing_text is None:
        text = profiles.dumps(new)
    else:
        text = profiles.replace_section_text(existing_text, new, "colour", origin=str(path))
        if name:
            text = profiles.replace_section_text(text, new, "profile", origin=str(path))
    png = None
    if plot is not None:
        from balloon_cli.colour.plot import fit_png

        png = fit_png(samples.ab, fit, threshold, title=f"profile {new.name!r}")
    if profiles.loads(text, origin=str(path)) != new:  # pragma: no cover - a bug guard
        raise ProfileError(f"internal error: {path} would not read back as written")
    atomic_write_text(path, text)
    plot_path = None
    if png is not None:
        plot_path = Path(plot)
        atomic_write_bytes(plot_path, png)
    share = pass_share(samples.ab, fit, threshold) if colour.is_plain_gaussian else \
        float(np.mean(cell_pass(samples.ab, params)))
    bg_share = None if bg_ab is None or bg_ab.shape[0] == 0 else \
        float(np.mean(cell_pass(bg_ab, params)))
    return FitReport(profile_path=path, created=existing_text is None, profile=new, fit=fit,
                     samples=samples, threshold=threshold, pass_share=share, plot_path=plot_path,
                     mixture=fitted.mixture, background_samples=0 if bg_ab is None else
                     int(bg_ab.shape[0]), background_pass_share=bg_share,
                     warnings=warnings, frames=got.frames, target=target,
                     previous_l_mean_max=previous)


def _pair(v: Any) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


def _matrix(m: Any) -> profiles.Matrix2:
    return ((float(m[0, 0]), float(m[0, 1])), (float(m[1, 0]), float(m[1, 1])))
