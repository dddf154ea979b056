"""The emulated ``/flash`` FAT filesystem: in memory, optionally mirrored to a host directory."""

from __future__ import annotations

import errno
import io
import os
import posixpath
import threading

ROOT = "/flash"
S_IFDIR = 0x4000
S_IFREG = 0x8000

DEFAULT_MAIN_PY = """\
# main.py -- put your code here!
import pyb, time
led = pyb.LED(3)
while True:
    led.on()
    time.sleep_ms(150)
    led.off()
    time.sleep_ms(100)
    led.on()
    time.sleep_ms(150)
    led.off()
    time.sleep_ms(600)
"""
DEFAULT_README = """\
Thank you for supporting the OpenMV project!

To download the IDE, please visit:
https://openmv.io/pages/download

Documentation is available at:
https://docs.openmv.io/
"""
DEFAULT_FILES = {".openmv_disk": b"", "README.txt": DEFAULT_README.encode(), "main.py": DEFAULT_MAIN_PY.encode()}
FLASH_SIZE = 11 * 1024 * 1024  # 88 Mbit QSPI NOR
BLOCK_SIZE = 4096


def oserror(code: int) -> OSError:
    """An OSError as MicroPython raises it: ``OSError: [Errno 2] ENOENT``."""
    return OSError(code, errno.errorcode.get(code, str(code)))


class FlashFS:
    """An in-memory FAT-like tree under ``/flash`` (thread-safe).

    Args:
        mirror_dir: if given, load ``/flash`` from this host directory (filling in the default
            files when it is empty) and write every change through to it.

    Example:
        >>> fs = FlashFS()
        >>> sorted(fs.listdir("/flash"))
        ['.openmv_disk', 'README.txt', 'main.py']
    """

    def __init__(self, mirror_dir: str | None = None) -> None:
        self._lock = threading.RLock()
        self._files: dict[str, bytes] = {}
        self._dirs: set[str] = {"/", ROOT}
        self._mirror = mirror_dir
        if mirror_dir is not None:
            os.makedirs(mirror_dir, exist_ok=True)
            self._load_mirror(mirror_dir)
        if not self._files and len(self._dirs) == 2:
            for name, data in DEFAULT_FILES.items():
                self.write_bytes(f"{ROOT}/{name}", data)

    # -- host-side helpers (tests, CLI) ------------------------------------------------------
    def read_bytes(self, path: str) -> bytes:
        """The content of an absolute or /flash-relative path."""
        with self._lock:
            path = self.abspath(ROOT, path)
            if path not in self._files:
                raise oserror(errno.ENOENT)
            return self._files[path]

    def write_bytes(self, path: str, data: bytes) -> None:
        with self._lock:
            path = self.abspath(ROOT, path)
            self._creating(path)
            if posixpath.dirname(path) not in self._dirs or path in self._dirs:
                raise oserror(errno.ENOENT if path not in self._dirs else errno.EISDIR)
            self._files[path] = bytes(data)
            self._sync(path)

    def exists(self, path: str) -> bool:
        path = self.abspath(ROOT, path)
        with self._lock:
            return path in self._files or path in self._dirs

    # -- the one checked mapping ----------------------------------------------------------------
    @staticmethod
    def inside(path: str) -> bool:
        """True for ``/flash`` and the paths under it (normalised absolute paths): the only
        storage the board has; ``/`` holds nothing but that mount."""
        return path == ROOT or path.startswith(ROOT + "/")

    @staticmethod
    def _creating(path: str) -> None:
        """Refuse to create `path` outside ``/flash``: directly in ``/`` MicroPython's VFS
        raises ENODEV (no filesystem is mounted there); deeper, nothing exists (ENOENT)."""
        if not FlashFS.inside(path):
            raise oserror(errno.ENODEV if posixpath.dirname(path) == "/" else errno.ENOENT)

    # -- the os-module operations -------------------------------------------------------------
    @staticmethod
    def abspath(cwd: str, path: str) -> str:
        if not isinstance(path, str):
            raise TypeError("can't convert %s to str" % type(path).__name__)
        joined = path if path.startswith("/") else posixpath.join(cwd, path)
        return posixpath.normpath(joined).replace("//", "/") or "/"

    def listdir(self, path: str) -> list[str]:
        with self._lock:
            if path not in self._dirs:
                raise oserror(errno.ENOTDIR if path in self._files else errno.ENOENT)
            prefix = path.rstrip("/") + "/"
            names = [p[len(prefix):] for p in list(self._dirs) + list(self._files)
                     if p.startswith(prefix) and p != path and "/" not in p[len(prefix):]]
            return sorted(names, key=lambda n: (n.lower(), n))

    def stat(self, path: str) -> tuple:
        with self._lock:
            if path in self._dirs:
                return (S_IFDIR, 0, 0, 0, 0, 0, 0, 0, 0, 0)
            if path in self._files:
                size = len(self._files[path])
                return (S_IFREG, 0, 0, 0, 0, 0, size, 0, 0, 0)
            raise oserror(errno.ENOENT)

    def remove(self, path: str) -> None:
        with self._lock:
            if not self.inside(path):
                raise oserror(errno.ENOENT if path != "/" else errno.EISDIR)
            if path in self._dirs:
                raise oserror(errno.EISDIR)
            if path not in self._files:
                raise oserror(errno.ENOENT)
            del self._files[path]
            self._sync(path, removed=True)

    def rename(self, src: str, dst: str) -> None:
        """FAT semantics: the destination must not exist (EEXIST)."""
        with self._lock:
            if not self.inside(src) or src == ROOT or (
                    src not in self._files and src not in self._dirs):
                raise oserror(errno.ENOENT)
            self._creating(dst)
            if dst == ROOT or dst.startswith(src + "/"):
                raise oserror(errno.EINVAL)
            if dst in self._files or dst in self._dirs:
                raise oserror(errno.EEXIST)
            if posixpath.dirname(dst) not in self._dirs:
                raise oserror(errno.ENOENT)
            if src in self._files:
                self._files[dst] = self._files.pop(src)
            else:
                moved = [p for p in list(self._dirs) + list(self._files) if p == src or p.startswith(src + "/")]
                for p in moved:
                    new = dst + p[len(src):]
                    if p in self._dirs:
                        self._dirs.discard(p)
                        self._dirs.add(new)
                    else:
                        self._files[new] = self._files.pop(p)
            if self._mirror is not None:
                os.replace(self._host(src), self._host(dst))

    def mkdir(self, path: str) -> None:
        with self._lock:
            if path in self._dirs or path in self._files:
                raise oserror(errno.EEXIST)
            self._creating(path)
            if posixpath.dirname(path) not in self._dirs:
                raise oserror(errno.ENOENT)
            self._dirs.add(path)
            if self._mirror is not None:
                os.makedirs(self._host(path), exist_ok=True)

    def rmdir(self, path: str) -> None:
        with self._lock:
            if not self.inside(path) or path not in self._dirs or path == ROOT:
                raise oserror(errno.ENOENT if path not in self._files else errno.ENOTDIR)
            if self.listdir(path):
                raise oserror(errno.EACCES)
            self._dirs.discard(path)
            if self._mirror is not None:
                os.rmdir(self._host(path))

    def statvfs(self) -> tuple:
        with self._lock:
            used = sum((len(d) + BLOCK_SIZE - 1) // BLOCK_SIZE for d in self._files.values())
        total = FLASH_SIZE // BLOCK_SIZE
        free = max(0, total - used)
        return (BLOCK_SIZE, BLOCK_SIZE, total, free, free, 0, 0, 0, 0, 255)

    def open(self, path: str, mode: str = "r"):
        """Open like MicroPython's VfsFat: binary or text (UTF-8, no newline translation)."""
        kind = set(mode)
        if not kind <= set("rwabx+t") or len(kind & set("rwax")) != 1:
            raise ValueError("invalid mode")
        with self._lock:
            if path in self._dirs:
                raise oserror(errno.EISDIR)
            exists = path in self._files
            if "r" in kind and not exists:
                raise oserror(errno.ENOENT)
            if not exists:
                self._creating(path)
            if "x" in kind and exists:
                raise oserror(errno.EEXIST)
            if not exists and posixpath.dirname(path) not in self._dirs:
                raise oserror(errno.ENOENT)
            initial = b"" if ("w" in kind or "x" in kind) else self._files.get(path, b"")
            if "w" in kind or "x" in kind:
                self._files[path] = b""
        handle = _FlashFile(self, path, initial, readable="r" in kind or "+" in kind,
                            writable=bool(kind & set("wax+")), append="a" in kind)
        if "b" in kind:
            return handle
        return io.TextIOWrapper(handle, encoding="utf-8", newline="")

    def commit(self, path: str, data: bytes) -> None:
        with self._lock:
            self._files[path] = data
            self._sync(path)

    # -- host mirror ---------------------------------------------------------------------------
    def reload(self) -> None:
        """Re-read the host directory: after a reset the camera sees what the host wrote to its
        USB drive (mass storage) meanwhile. No-op without a mirror."""
        if self._mirror is None:
            return
        with self._lock:
            self._files.clear()
            self._dirs = {"/", ROOT}
            self._load_mirror(self._mirror)

    def _host(self, path: str) -> str:
        """The host file of ``/flash/...`` `path` inside the mirror directory, never outside it
        (no ``..`` or ``.`` part, and no symbolic link on the way that leads out)."""
        assert self._mirror is not None
        if not self.inside(path):
            raise oserror(errno.ENOENT)
        parts = [p for p in path[len(ROOT):].split("/") if p]
        if any(p in (".", "..") for p in parts):
            raise oserror(errno.ENOENT)
        host = os.path.join(self._mirror, *parts)
        root = os.path.realpath(self._mirror)
        real = os.path.realpath(host)
        if real != root and not real.startswith(root + os.sep):
            raise oserror(errno.EACCES)
        return host

    def _sync(self, path: str, removed: bool = False) -> None:
        if self._mirror is None or not path.startswith(ROOT + "/"):
            return
        host = self._host(path)
        if removed:
            os.remove(host)
        else:
            with open(host, "wb") as f:
                f.write(self._files[path])

    def _load_mirror(self, root: str) -> None:
        # Symbolic links are left out: they could show the camera files outside the directory.
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = [d for d in dirnames if not os.path.islink(os.path.join(dirpath, d))]
            rel = os.path.relpath(dirpath, root)
            base = ROOT if rel == "." else f"{ROOT}/{rel.replace(os.sep, '/')}"
            self._dirs.add(base)
            for name in filenames:
                if os.path.islink(os.path.join(dirpath, name)):
                    continue
                with open(os.path.join(dirpath, name), "rb") as f:
                    self._files[f"{base}/{name}"] = f.read()


class _FlashFile(io.BytesIO):
    """A binary file on the emulated flash; its content is committed on flush and close."""

    def __init__(self, fs: FlashFS, path: str, initial: bytes, *, readable: bool, writable: bool,
                 append: bool) -> None:
        super().__init__(initial)
        self._fs, self._path = fs, path
        self._readable, self._writable, self._append = readable, writable, append
        if append:
            self.seek(0, io.SEEK_END)

    def readable(self) -> bool:
        return self._readable

    def writable(self) -> bool:
        return self._writable

    def read(self, size: int | None = -1) -> bytes:
        if not self._readable:
            raise oserror(errno.EINVAL)
        return super().read(size)

    def readinto(self, buffer) -> int:
        if not self._readable:
            raise oserror(errno.EINVAL)
        return super().readinto(buffer)

    def write(self, data) -> int:
        if not self._writable:
            raise oserror(errno.EINVAL)
        if self._append:
            self.seek(0, io.SEEK_END)
        return super().write(data)

    def flush(self) -> None:
        if not self.closed and self._writable:
            self._fs.commit(self._path, self.getvalue())
        super().flush()

    def close(self) -> None:
        if not self.closed:
            self.flush()
        super().close()

    def __repr__(self) -> str:
        return "<io.FileIO 20>" if self._readable else "<io.FileIO 21>"
