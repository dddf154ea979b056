"""File operations on the camera, written once on the two transport primitives.

Every method here only calls ``self.exec(code)`` and ``self.eval(expr)`` (mpremote's
``Transport`` does the same), so any transport that provides those two gets them.
"""

from __future__ import annotations

import ast
import hashlib
import re
from dataclasses import dataclass
from typing import Callable

from .errors import DeviceError, ProtocolError

ProgressCallback = Callable[[int, int], None]
_FS_CHUNK = 256


@dataclass(frozen=True)
class FileEntry:
    """One entry of a directory listing on the camera."""

    name: str
    size: int
    is_dir: bool


class FilesystemOps:
    """Mixin: ``fs_put``/``fs_get``/``fs_sha256``/``fs_ls``/… on top of ``exec`` and ``eval``."""

    def exec(self, code, timeout=None, on_output=None) -> bytes:  # pragma: no cover - provided
        raise NotImplementedError

    def eval(self, expr, timeout=None):  # pragma: no cover - provided by the transport
        raise NotImplementedError

    def fs_put(self, path: str, data: bytes, chunk_size: int = _FS_CHUNK,
               progress_callback: ProgressCallback | None = None, verify: bool = True) -> None:
        """Write ``data`` to ``path`` on the camera, via a temporary file, verified by SHA-256.

        The file appears under its name only once its hash matched, so a failed upload never
        leaves a truncated ``main.py`` behind.

        Args:
            path: e.g. ``"/flash/main.py"`` or ``"main.py"`` (relative to /flash).
            chunk_size: bytes per write command.
            progress_callback: called as ``(bytes_done, bytes_total)``.
            verify: compare the device's SHA-256 of the written file with ours.

        Raises:
            DeviceError: the hash did not match (the temporary file is removed).
        """
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        data = bytes(data)
        temp = path + ".part"
        total = len(data)
        self.exec(f"_bf=open({temp!r},'wb')\n_bw=_bf.write")
        try:
            if progress_callback:
                progress_callback(0, total)
            for offset in range(0, total, chunk_size):
                self.exec(f"_bw({data[offset:offset + chunk_size]!r})")
                if progress_callback:
                    progress_callback(min(offset + chunk_size, total), total)
            self.exec("_bf.close()\ndel _bf,_bw")
            if verify:
                remote = self.fs_sha256(temp)
                local = hashlib.sha256(data).hexdigest()
                if remote != local:
                    raise DeviceError(f"verification of {path} failed: the camera has sha256 {remote[:12]}…, "
                                      f"expected {local[:12]}…", "the flash may be full or the link noisy; retry")
            self.exec(f"import os\ntry:\n os.remove({path!r})\nexcept OSError:\n pass\nos.rename({temp!r},{path!r})")
        except BaseException:
            self._try_remove(temp)
            raise

    def _try_remove(self, path: str) -> None:
        try:
            self.exec(f"import os\ntry:\n _bf.close()\nexcept Exception:\n pass\ntry:\n os.remove({path!r})\nexcept OSError:\n pass")
        except (DeviceError, KeyboardInterrupt):
            pass

    def fs_get(self, path: str, chunk_size: int = _FS_CHUNK,
               progress_callback: ProgressCallback | None = None) -> bytes:
        """Read a file from the camera.

        Raises:
            RemoteError: e.g. ``OSError: [Errno 2] ENOENT`` if it does not exist.
        """
        total = self.eval(f"__import__('os').stat({path!r})[6]")
        self.exec(f"_bf=open({path!r},'rb')\n_br=_bf.read")
        chunks = []
        done = 0
        try:
            while True:
                chunk = self.eval(f"_br({chunk_size})")
                if not isinstance(chunk, bytes):
                    raise ProtocolError(f"reading {path} returned {type(chunk).__name__}, not bytes")
                if not chunk:
                    break
                chunks.append(chunk)
                done += len(chunk)
                if progress_callback:
                    progress_callback(done, total)
        finally:
            self.exec("_bf.close()\ndel _bf,_br")
        return b"".join(chunks)

    def fs_sha256(self, path: str) -> str:
        """Hex SHA-256 of a file, computed on the camera (``hashlib`` + ``binascii``)."""
        code = (f"import hashlib,binascii\n_bh=hashlib.sha256()\nwith open({path!r},'rb') as _bf:\n"
                " while True:\n  _bc=_bf.read(512)\n  if not _bc:\n   break\n  _bh.update(_bc)\n"
                "print(repr(binascii.hexlify(_bh.digest()).decode()))\ndel _bh,_bc,_bf")
        text = self.exec(code).decode("utf-8", "replace").strip()
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            value = None
        if not isinstance(value, str) or not re.fullmatch(r"[0-9a-f]{64}", value):
            raise ProtocolError(f"unexpected sha256 answer for {path}: {text[:80]!r}", "retry")
        return value

    def fs_ls(self, path: str = "") -> list[FileEntry]:
        """List a directory (default: the camera's cwd, /flash)."""
        args = repr(path) if path else ""
        entries = self.eval(f"[(e[0],e[1],e[3] if len(e)>3 else 0) for e in __import__('os').ilistdir({args})]")
        return [FileEntry(name, size, bool(mode & 0x4000)) for name, mode, size in entries]

    def fs_exists(self, path: str) -> bool:
        """True if ``path`` exists on the camera."""
        code = f"import os\ntry:\n os.stat({path!r})\n print(1)\nexcept OSError:\n print(0)"
        return self.exec(code).strip() == b"1"

    def fs_rename(self, src: str, dst: str) -> None:
        """Rename; fails with ``OSError: [Errno 17] EEXIST`` if ``dst`` exists (FAT)."""
        self.exec(f"import os\nos.rename({src!r},{dst!r})")

    def fs_remove(self, path: str) -> None:
        """Delete a file."""
        self.exec(f"import os\nos.remove({path!r})")
