"""``sys``, ``os``, ``hashlib``, ``gc`` and ``micropython`` as the Nicla's MicroPython has them."""

from __future__ import annotations

import hashlib as _hashlib

from ..fs import S_IFDIR, oserror
from .factory import new_module


def make_sys(runtime):
    def exit(code=0):
        raise SystemExit(code)

    def print_exception(exc, file=None):
        (file or runtime.stdout).write(runtime.format_exception(exc))

    impl = type("implementation", (), {"name": "micropython", "version": (1, 25, 0, ""),
                                       "_machine": "Arduino Nicla Vision with STM32H747"})()
    return new_module(
        "sys", stdout=runtime.stdout, stderr=runtime.stdout, exit=exit,
        print_exception=print_exception, implementation=impl, platform="pyboard",
        version="3.4.0; MicroPython v1.25.0", version_info=(3, 4, 0), byteorder="little",
        maxsize=2**31 - 1, path=["", "/flash", "/flash/lib"], argv=[], modules=runtime.modules,
    )


def make_os(runtime):
    fs = runtime.fs

    def getcwd():
        return runtime.cwd

    def chdir(path):
        target = runtime.abspath(path)
        if fs.stat(target)[0] != S_IFDIR:
            raise oserror(20)  # ENOTDIR
        runtime.cwd = target

    def ilistdir(path=""):
        target = runtime.abspath(path or runtime.cwd)
        for name in fs.listdir(target):
            mode, size = fs.stat(target.rstrip("/") + "/" + name)[0], fs.stat(target.rstrip("/") + "/" + name)[6]
            yield (name, mode, 0, size)

    def listdir(path=""):
        return [entry[0] for entry in ilistdir(path)]

    def uname():
        return ("pyboard", "pyboard", "1.25.0", "v1.25.0 on OpenMV v4.8.1", "Arduino Nicla Vision with STM32H747")

    return new_module(
        "os", getcwd=getcwd, chdir=chdir, ilistdir=ilistdir, listdir=listdir,
        stat=lambda p: fs.stat(runtime.abspath(p)),
        remove=lambda p: fs.remove(runtime.abspath(p)),
        unlink=lambda p: fs.remove(runtime.abspath(p)),
        rename=lambda a, b: fs.rename(runtime.abspath(a), runtime.abspath(b)),
        mkdir=lambda p: fs.mkdir(runtime.abspath(p)),
        rmdir=lambda p: fs.rmdir(runtime.abspath(p)),
        statvfs=lambda p="/flash": fs.statvfs(), sync=lambda: None, uname=uname,
        urandom=lambda n: bytes((i * 73 + 41) & 0xFF for i in range(n)), sep="/",
    )


class _Hash:
    """MicroPython hash objects have update() and digest() only (no hexdigest)."""

    def __init__(self, name: str, data: bytes = b"") -> None:
        self._h = _hashlib.new(name, bytes(data))

    def update(self, data) -> None:
        self._h.update(bytes(data))

    def digest(self) -> bytes:
        return self._h.digest()


def make_hashlib(runtime):
    return new_module("hashlib", sha256=lambda data=b"": _Hash("sha256", data),
                      sha1=lambda data=b"": _Hash("sha1", data), md5=lambda data=b"": _Hash("md5", data))


def make_gc(runtime):
    return new_module("gc", collect=lambda: None, mem_free=lambda: 262_144, mem_alloc=lambda: 38_912,
                      enable=lambda: None, disable=lambda: None, isenabled=lambda: True,
                      threshold=lambda *a: -1)


def make_micropython(runtime):
    def identity(f=None, *a, **k):
        return f

    return new_module(
        "micropython", const=lambda x: x, native=identity, viper=identity,
        opt_level=lambda *a: 0, mem_info=lambda *a: None, qstr_info=lambda *a: None,
        alloc_emergency_exception_buf=lambda n: None, schedule=lambda f, arg: f(arg),
        kbd_intr=lambda c: None, heap_lock=lambda: 0, heap_unlock=lambda: 0,
    )
