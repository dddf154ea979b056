"""Optional compiled kernels, built from this package's sources at install time.

What is compiled (by ``hatch_build.py`` during ``pip install``, or ``make native``):

* ``balloon_cli._native.portable``: the decision files of
  :mod:`balloon_cli.pipeline.portable`, compiled as they are by Cython (the typed
  ``*.pxd`` files beside them only declare C types for loop variables). The camera runs
  the same ``.py`` text in MicroPython; the host runs it compiled.
* ``balloon_cli._native.<name>`` for every ``<name>.pyx`` here: host-only kernels with
  a pure numpy/OpenCV twin (in :mod:`balloon_cli.imlib`; ``cellmask``'s in
  :mod:`balloon_cli.pipeline.measure`), proven equal by the tests.

The build records the SHA-256 of every source it compiled in ``_built.json``; a module
whose source has changed since (an edited checkout) is not used, so a stale build can
slow the host down but never change a result. ``BALLOON_NATIVE=0`` turns every kernel
off (the pure-Python path, used by the parity tests).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import os
from pathlib import Path
from types import ModuleType

_HERE = Path(__file__).resolve().parent
_PACKAGE = _HERE.parent
#: Where the build writes the hashes of what it compiled.
BUILT_JSON = _HERE / "_built.json"


#: The compiled portable modules (every decision file; ``frame`` imports the others).
PORTABLE = ("portable.blobs", "portable.confidence", "portable.frame", "portable.kalman")


def source_digest(paths: list[Path]) -> str:
    """SHA-256 over the bytes of `paths`, in order (what the build records)."""
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode())
        h.update(b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()


def sources_of(name: str) -> list[Path]:
    """The source files a compiled module `name` is built from (``.py``/``.pxd``/``.pyx``)."""
    if name.startswith("portable."):
        base = _PACKAGE / "pipeline" / "portable" / name.split(".", 1)[1]
        return [p for p in (base.with_suffix(".py"), base.with_suffix(".pxd")) if p.exists()]
    return [p for p in (_HERE / f"{name}.pyx", _HERE / f"{name}.pxd") if p.exists()]


def enabled() -> bool:
    """False when ``BALLOON_NATIVE=0`` is set."""
    return os.environ.get("BALLOON_NATIVE", "1").strip() not in ("0", "no", "false", "off")


@functools.lru_cache(maxsize=None)
def _built() -> dict[str, str]:
    try:
        return json.loads(BUILT_JSON.read_text())
    except (OSError, ValueError):
        return {}


@functools.lru_cache(maxsize=None)
def _load(name: str) -> ModuleType | None:
    want = _built().get(name)
    srcs = sources_of(name)
    if want is None or not srcs or source_digest(srcs) != want:
        return None
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ImportError:
        return None


def native(name: str) -> ModuleType | None:
    """The compiled module `name` (e.g. ``"portable.confidence"``, ``"means"``), or None
    when it was not built, was built from other sources, or ``BALLOON_NATIVE=0``."""
    if not enabled():
        return None
    return _load(name)


def fix_hint() -> str:
    """How to get the compiled kernels here: ``make native`` in a source checkout, else a
    reinstall that compiles them (it needs a C compiler and the Python headers)."""
    if (_PACKAGE.parent / "hatch_build.py").exists():
        return "run `make native` in the checkout (needs a C compiler)"
    return ("install a C compiler (e.g. apt-get install build-essential python3-dev), then "
            "pip install --force-reinstall --no-binary balloon-cli balloon-cli")


def status() -> dict[str, str]:
    """Each known compiled module -> ``"native"``, ``"stale"``, ``"missing"`` or ``"off"``."""
    names = sorted(set(_built()) | set(PORTABLE)
                   | {p.stem for p in _HERE.glob("*.pyx")})
    out = {}
    for n in names:
        if not enabled():
            out[n] = "off"
        elif _load(n) is not None:
            out[n] = "native"
        else:
            out[n] = "stale" if n in _built() else "missing"
    return out
