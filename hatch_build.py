"""Build the optional compiled kernels of ``balloon_cli._native`` (Cython + the C compiler).

Used two ways:

* as hatchling's custom build hook (``[tool.hatch.build.hooks.custom]``): ``pip install``
  of a wheel or an editable checkout compiles in place, then ships the extensions;
* directly: ``python hatch_build.py`` (``make native``) rebuilds in place after an edit.

Compiled: every portable decision file (``balloon_cli/pipeline/portable/<m>.py``, with its
typing ``<m>.pxd`` when there is one) as ``balloon_cli._native.portable.<m>``, and every
``balloon_cli/_native/<name>.pyx``. The SHA-256 of each module's sources goes into
``balloon_cli/_native/_built.json``; the loader uses a module only while they match.

Without Cython or a working C compiler, or with ``BALLOON_NATIVE=0``, nothing is compiled
and the package stays pure Python (slower ``balloon eval``, identical results).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import sysconfig
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parent
PKG = ROOT / "balloon_cli"
NATIVE = PKG / "_native"
PORTABLE = PKG / "pipeline" / "portable"
PORTABLE_MODULES = ("blobs", "confidence", "frame", "kalman")
# No fused multiply-adds the source did not ask for: compiled floats must equal CPython's.
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math"]
#: Strip the symbols and debug info Python's own build flags (-g) put in (means.so 1.2 MB ->
#: about 0.2 MB); GNU ld only, elsewhere the linker's default.
LDFLAGS = ["-s"] if sys.platform.startswith("linux") else []


def _digest(paths: list[Path]) -> str:
    """balloon_cli._native.source_digest, loaded from its file alone: the build runs
    before the package's dependencies are installed, so the package is not imported."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_balloon_native_loader", NATIVE / "__init__.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.source_digest(paths)


def _plan() -> list[tuple[str, list[Path]]]:
    """(module name under balloon_cli._native, its source files; the first is compiled)."""
    out = []
    for m in PORTABLE_MODULES:
        srcs = [PORTABLE / f"{m}.py"] + ([PORTABLE / f"{m}.pxd"] if (PORTABLE / f"{m}.pxd").exists() else [])
        out.append((f"portable.{m}", srcs))
    for pyx in sorted(NATIVE.glob("*.pyx")):
        pxd = pyx.with_suffix(".pxd")
        out.append((pyx.stem, [pyx] + ([pxd] if pxd.exists() else [])))
    return out


def ext_suffix() -> str:
    return sysconfig.get_config_var("EXT_SUFFIX") or ".so"


def target_path(name: str, native_dir: Path = NATIVE) -> Path:
    """Where the extension of module `name` goes (in the source tree by default)."""
    *pkg, mod = name.split(".")
    return native_dir.joinpath(*pkg, mod + ext_suffix())


_CYTHON_LOCK = threading.Lock()


def _compile_one(name, srcs, cythonize, Distribution, Extension, build_ext, native_dir) -> Path:
    """Cythonize and compile one module in a scratch directory; copy the extension in place."""
    *pkg, mod = name.split(".")
    with tempfile.TemporaryDirectory(prefix="balloon-native-") as tmp:
        # Compile a copy under the module's own package path, so that the extension's
        # name (balloon_cli._native.portable.<m>) and its relative imports are right.
        src_root = Path(tmp) / "src"
        dest = src_root.joinpath("balloon_cli", "_native", *pkg)
        dest.mkdir(parents=True)
        for s in srcs:
            shutil.copyfile(s, dest / f"{mod}{s.suffix}")
        for d in [src_root / "balloon_cli", *(src_root.joinpath("balloon_cli", "_native", *pkg[:i])
                                              for i in range(len(pkg) + 1))]:
            (d / "__init__.py").touch()
        main = dest / f"{mod}{srcs[0].suffix}"
        ext = Extension(f"balloon_cli._native.{name}", [str(main)], extra_compile_args=CFLAGS,
                        extra_link_args=LDFLAGS)
        with _CYTHON_LOCK:  # Cython's translator keeps global state: one at a time
            modules = cythonize([ext], language_level=3, quiet=True,
                                compiler_directives={"binding": False})
        cmd = build_ext(Distribution({"name": "balloon-native", "ext_modules": modules}))
        cmd.build_lib = str(Path(tmp) / "lib")
        cmd.build_temp = str(Path(tmp) / "tmp")
        cmd.ensure_finalized()
        cmd.run()
        produced = Path(tmp, "lib", "balloon_cli", "_native", *pkg, mod + ext_suffix())
        target = target_path(name, native_dir)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp_target = target.with_name(target.name + ".tmp")
        shutil.copyfile(produced, tmp_target)
        os.replace(tmp_target, target)  # an importer never sees a half-written extension
    return target


def build_native(log=print, native_dir: Path = NATIVE) -> list[Path]:
    """Compile every module into `native_dir` (in place by default: the source tree's
    ``balloon_cli/_native``); returns the extension files (empty when skipped).

    Never raises for a missing tool or a failed compile: it logs one line and leaves the
    pure-Python package. An in-place build rewrites ``_built.json`` with what it compiled
    (``BALLOON_NATIVE=0`` removes it: the pure-Python install it asks for).
    """
    built_json = native_dir / "_built.json"
    if os.environ.get("BALLOON_NATIVE", "1").strip() in ("0", "no", "false", "off"):
        log("balloon: BALLOON_NATIVE=0: compiled kernels not built (pure Python)")
        if native_dir == NATIVE:
            built_json.unlink(missing_ok=True)
        return []
    try:
        from Cython.Build import cythonize
        from setuptools import Distribution, Extension
        from setuptools.command.build_ext import build_ext
    except ImportError as exc:
        log(f"balloon: compiled kernels not built ({exc}); pure Python is used")
        return []
    from concurrent.futures import ThreadPoolExecutor

    def one(item):
        name, srcs = item
        try:
            return name, srcs, _compile_one(name, srcs, cythonize, Distribution, Extension,
                                            build_ext, native_dir), None
        except Exception as exc:  # no compiler, a compile error: this module stays pure
            return name, srcs, None, exc

    done: dict[str, str] = {}
    outputs: list[Path] = []
    # The C compiler runs outside the GIL: one module per core at a time.
    with ThreadPoolExecutor(max(1, min(4, os.cpu_count() or 1))) as pool:
        for name, srcs, target, exc in pool.map(one, _plan()):
            if exc is not None:
                log(f"balloon: {name} not compiled ({type(exc).__name__}: {exc}); "
                    f"pure Python is used for it")
                continue
            outputs.append(target)
            done[name] = _digest(srcs)
    native_dir.mkdir(parents=True, exist_ok=True)
    built_json.write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
    log(f"balloon: compiled {len(outputs)} kernels into {native_dir}")
    return outputs


try:
    from hatchling.builders.hooks.plugin.interface import BuildHookInterface
except ImportError:  # run directly without hatchling
    BuildHookInterface = object  # type: ignore[assignment,misc]


class NativeBuildHook(BuildHookInterface):  # type: ignore[misc,valid-type]
    """Editable installs compile in place (the checkout imports them from there); a
    standard wheel compiles into a scratch directory and carries the extensions (with a
    platform tag), leaving the source tree as it was."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        if self.target_name != "wheel":
            return
        log = lambda m: self.app.display_info(m)  # noqa: E731
        if version == "editable":
            build_native(log=log)
            return
        self._scratch = tempfile.mkdtemp(prefix="balloon-wheel-native-")
        native_dir = Path(self._scratch) / "balloon_cli" / "_native"
        outputs = build_native(log=log, native_dir=native_dir)
        if not outputs:
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        for path in outputs + [native_dir / "_built.json"]:
            build_data["force_include"][str(path)] = str(path.relative_to(self._scratch))

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        scratch = getattr(self, "_scratch", None)
        if scratch:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(0 if build_native() else 1)
