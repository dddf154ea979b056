"""Which kernels the host detector runs, chosen in one place.

The decisions are the files of ``portable/``: their compiled build when it is installed and
current, else the ``.py`` files themselves (the same source text, see
:mod:`balloon_cli._native`; the compiled one is only faster; all four modules come from the
same side, since ``frame`` calls the others). The measuring half has compiled kernels too
(``means``, ``cellmask``, ``blobs_native``, ``resize``) with numpy or OpenCV twins. Results are identical either
way (tests/test_native.py); ``BALLOON_NATIVE=0`` turns every compiled kernel off.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

from balloon_cli._native import PORTABLE, fix_hint, native

#: The compiled measuring kernels the detector uses.
MEASURE_KERNELS = ("means", "cellmask", "blobs_native", "resize")
#: ``Detector(kernels=...)``: ``auto`` every compiled kernel that is built, ``compiled`` all
#: of them or an error, ``pure`` none.
CHOICES = ("auto", "compiled", "pure")


def portable_modules(compiled: bool | None = None) -> SimpleNamespace:
    """``.confidence``, ``.kalman``, ``.blobs``, ``.frame`` modules and ``.compiled``.

    Args:
        compiled: None (default) = compiled when every module is available; False = the
            ``.py`` modules; True = compiled or raise RuntimeError.
    """
    from balloon_cli.pipeline.portable import blobs, confidence, frame, kalman

    pure = SimpleNamespace(confidence=confidence, kalman=kalman, blobs=blobs, frame=frame,
                           compiled=False)
    if compiled is False:
        return pure
    mods = {name.split(".", 1)[1]: native(name) for name in PORTABLE}
    if any(m is None for m in mods.values()):
        if compiled:
            raise RuntimeError(f"the compiled portable modules are not built or are stale "
                               f"({fix_hint()})")
        return pure
    return SimpleNamespace(**mods, compiled=True)


@dataclass(frozen=True)
class Kernels:
    """The kernels one detector runs.

    Attributes:
        decisions: the portable decision modules (see :func:`portable_modules`).
        native: measure with the compiled kernels where they are built (False: numpy).
    """

    decisions: SimpleNamespace
    native: bool

    @property
    def compiled(self) -> bool:
        """True when the compiled decisions and every compiled measuring kernel run."""
        return bool(self.decisions.compiled and self.native
                    and all(native(m) is not None for m in MEASURE_KERNELS))


def choose_kernels(choice: str = "auto") -> Kernels:
    """The :class:`Kernels` for ``auto``, ``compiled`` or ``pure`` (see :data:`CHOICES`).

    Raises:
        ValueError: an unknown choice.
        RuntimeError: ``compiled`` when a kernel is not built or stale (``make native``).
    """
    if choice not in CHOICES:
        raise ValueError(f"kernels must be one of {', '.join(CHOICES)}, got {choice!r}")
    if choice == "pure":
        return Kernels(portable_modules(False), native=False)
    kernels = Kernels(portable_modules(True if choice == "compiled" else None), native=True)
    if choice == "compiled" and not kernels.compiled:
        raise RuntimeError(f"the compiled measuring kernels are not built or are stale "
                           f"({fix_hint()})")
    return kernels
