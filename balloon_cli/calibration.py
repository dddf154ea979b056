"""Fitting a colour model from sample files into a profile: the core of `balloon fit`."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.colour import GaussianFit, ellipse_axes, fit_gaussian, pass_share
from balloon_cli.errors import ProfileError
from balloon_cli.fsio import atomic_write_bytes, atomic_write_text
from balloon_cli.samples import SampleSet, read_samples

DEFAULT_EPSILON = 0.2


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
        pass_share: share of the samples with confidence > T.
        plot_path: the PNG written, or None.
    """

    profile_path: Path
    created: bool
    profile: profiles.Profile
    fit: GaussianFit
    samples: SampleSet
    threshold: float
    pass_share: float
    plot_path: Path | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        major, minor, angle = ellipse_axes(self.fit.model_covariance)
        colour = self.profile.require_colour()
        return {
            "profile": str(self.profile_path),
            "created": self.created,
            "name": self.profile.name,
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
        }


def fit_files(paths: Sequence[str | os.PathLike[str]], *, output: str | None = None,
              name: str | None = None, epsilon: float | None = None, robust: bool = False,
              plot: str | os.PathLike[str] | None = None) -> FitReport:
    """Read sample files, fit the Gaussian colour model and write it into a profile.

    Nothing is written unless everything succeeds: samples are read, the model fitted and
    the profile and plot rendered in memory first, then written atomically.

    Args:
        paths: sample files (CSV or legacy text).
        output: ``--profile``-style name or path; default: the first file's stem.
        name: the profile's name; default: the existing profile's, else the output's stem.
        epsilon: looseness; None means the seed's 0.2. Passing it explicitly also accepts
            identical or collinear samples.
        robust: drop outliers (see :func:`balloon_cli.colour.fit_gaussian`).
        plot: write a PNG of the fit here.

    Raises:
        SampleError, FitError, ProfileError, OutputError.
    """
    samples = read_samples(paths)
    target = profiles.resolve(output if output else Path(os.fspath(paths[0])).stem,
                              for_writing=True)
    existing_text: str | None = None
    if target.exists():
        existing = profiles.load(target)  # an invalid profile is reported, never overwritten
        existing_text = target.read_text(encoding="utf-8")
        base = existing.renamed(name) if name else existing
    else:
        base = profiles.Profile.new(name or target.stem)
    eps = DEFAULT_EPSILON if epsilon is None else epsilon
    fit = fit_gaussian(samples.ab, eps, robust=robust, allow_singular=epsilon is not None)
    colour = profiles.Colour(
        mean=(float(fit.mean[0]), float(fit.mean[1])),
        covariance=((float(fit.covariance[0, 0]), float(fit.covariance[0, 1])),
                    (float(fit.covariance[1, 0]), float(fit.covariance[1, 1]))),
        epsilon=eps,
        n_samples=fit.n_samples,
        sources=tuple(profiles.Source(file=f, sha256=h) for f, h in samples.sources),
    )
    new = base.with_colour(colour)
    threshold = new.detector.threshold
    if existing_text is None:
        text = profiles.dumps(new)
    else:
        text = profiles.replace_section_text(existing_text, new, "colour", origin=str(target))
        if name:
            text = profiles.replace_section_text(text, new, "profile", origin=str(target))
    png = None
    if plot is not None:
        from balloon_cli.plots import fit_png

        png = fit_png(samples.ab, fit, threshold, title=f"profile {new.name!r}")
    if profiles.loads(text, origin=str(target)) != new:  # pragma: no cover - a bug guard
        raise ProfileError(f"internal error: {target} would not read back as written")
    atomic_write_text(target, text)
    plot_path = None
    if png is not None:
        plot_path = Path(plot)
        atomic_write_bytes(plot_path, png)
    return FitReport(profile_path=target, created=existing_text is None, profile=new, fit=fit,
                     samples=samples, threshold=threshold,
                     pass_share=pass_share(samples.ab, fit, threshold), plot_path=plot_path)
