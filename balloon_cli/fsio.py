"""Writing files so that a failure never damages what was there before."""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from balloon_cli.errors import OutputError


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open a temporary file beside `path`; on success fsync it and rename it into place.

    If the body raises, the temporary file is removed and `path` is untouched.

    Args:
        path: the file to create or replace.
        mode: ``"w"`` for text (UTF-8, ``\\n`` line ends) or ``"wb"`` for bytes.

    Example:
        >>> with atomic_writer("profiles/green.toml") as f:  # doctest: +SKIP
        ...     f.write(text)
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
    tmp = Path(tmp_name)
    try:
        if mode == "w":
            handle: IO = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        else:
            handle = os.fdopen(fd, "wb")
        with handle:
            yield handle
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    publish(tmp, target)


def publish(tmp: Path, target: str | os.PathLike[str], *, mode: int | None = None) -> None:
    """Put the finished temporary file `tmp` in place as `target`: fsync it, give it
    `target`'s permissions (or `mode`; 0o644 for a new file), rename it, fsync the
    directory. On failure `tmp` is removed, `target` is untouched, and an OSError becomes
    one OutputError naming `target`."""
    target = Path(target)
    try:
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        if mode is None:
            # Keep the permissions of the file we replace.
            mode = target.stat().st_mode & 0o7777 if target.exists() else 0o644
        os.chmod(tmp, mode)
        os.replace(tmp, target)
        _fsync_dir(target.parent if str(target.parent) else Path("."))
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Replace `path` with `text` atomically (temp file, fsync, rename)."""
    with atomic_writer(path, "w") as handle:
        handle.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace `path` with `data` atomically (temp file, fsync, rename)."""
    with atomic_writer(path, "wb") as handle:
        handle.write(data)


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of `data`."""
    return hashlib.sha256(data).hexdigest()


def _fsync_dir(directory: Path) -> None:
    # Make the rename itself durable; not every platform allows opening a directory.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.abspath(a) == os.path.abspath(b)


def check_outputs(outputs: dict[str, str | os.PathLike[str] | None],
                  inputs: list[str | os.PathLike[str] | None] = (), *, force: bool = False,
                  directories: tuple[str, ...] = (), replaceable: tuple[str, ...] = (),
                  makes_parent: tuple[str, ...] = ()) -> None:
    """The output rule of every command that writes, checked before any work starts.

    Args:
        outputs: option name (``--csv``) -> the path it writes (None: not given).
        inputs: the files the command reads (None entries are skipped).
        force: an existing output may be replaced.
        directories: options whose path is a directory of files (``--plot DIR``).
        replaceable: options that update their file by design (``fit -o`` on an existing
            profile): existing is fine without `force`, being an input is not.
        makes_parent: options whose writer creates the parent directory (``./profiles``).

    Raises:
        OutputError: an output that is an input (the same path, or the same file by inode),
            two options naming the same file, an existing output without `force`, a
            directory where a file goes (or a file where a directory goes), or a parent
            directory that does not exist. The message names the option and the fix.
    """
    seen: dict[Path, str] = {}
    ins = [Path(p) for p in inputs if p is not None]
    for option, value in outputs.items():
        if value is None:
            continue
        path = Path(value)
        for inp in ins:
            if _same(path, inp):
                raise OutputError(f"{option} {path} is an input of this command: refusing to "
                                  f"overwrite it", hint="write to another file")
        for other_path, other in seen.items():
            if _same(path, other_path):
                raise OutputError(f"{option} and {other} both name {path}",
                                  hint="give each output its own file")
        seen[path] = option
        if option in directories:
            if path.exists() and not path.is_dir():
                raise OutputError(f"{option} {path} is a file, not a directory",
                                  hint="pass a directory (it is created if missing)")
            continue
        if path.is_dir():
            raise OutputError(f"{option} {path} is a directory", hint="pass a file name")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir() and option not in makes_parent:
            raise OutputError(f"{option} {path}: the directory {parent} does not exist",
                              hint="create it first")
        if parent.is_dir() and not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {path}: the directory {parent} is not writable",
                              hint="write somewhere you can, or fix its permissions")
        if path.exists() and not force and option not in replaceable:
            raise OutputError(f"{option} {path} exists", hint="pass --force to replace it")
