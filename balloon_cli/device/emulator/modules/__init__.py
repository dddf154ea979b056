"""Fake MicroPython / OpenMV modules importable by scripts running on the emulator.

Each factory takes the :class:`~balloon_cli.device.emulator.runtime.Runtime` and returns a fresh
module, so a soft reset re-imports everything like the real VM does.
"""

from __future__ import annotations

import importlib
import types
from typing import Callable

_PASSTHROUGH = {  # MicroPython modules whose CPython namesake behaves the same for our scripts
    "math": "math", "cmath": "cmath", "struct": "struct", "ustruct": "struct", "json": "json",
    "ujson": "json", "random": "random", "urandom": "random", "array": "array", "uarray": "array",
    "collections": "collections", "ucollections": "collections", "re": "re", "ure": "re",
    "errno": "errno", "uerrno": "errno", "heapq": "heapq", "uheapq": "heapq", "io": "io",
    "uio": "io", "binascii": "binascii", "ubinascii": "binascii",
}


def _passthrough(real_name: str) -> Callable:
    def factory(runtime) -> types.ModuleType:
        return importlib.import_module(real_name)

    return factory


def make_builtin_modules() -> dict[str, Callable]:
    """Map of importable module name → factory(runtime)."""
    from . import core, image, peripherals, sensor

    table: dict[str, Callable] = {name: _passthrough(real) for name, real in _PASSTHROUGH.items()}
    for name in ("sys", "usys"):
        table[name] = core.make_sys
    for name in ("os", "uos"):
        table[name] = core.make_os
    for name in ("hashlib", "uhashlib"):
        table[name] = core.make_hashlib
    table["gc"] = core.make_gc
    table["micropython"] = core.make_micropython
    for name in ("time", "utime"):
        table[name] = peripherals.make_time
    table["machine"] = peripherals.make_machine
    table["pyb"] = peripherals.make_pyb
    table["omv"] = peripherals.make_omv
    table["sensor"] = sensor.make_sensor
    table["csi"] = sensor.make_csi
    table["image"] = image.make_image
    return table

