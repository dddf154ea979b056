"""Rendering the camera's MicroPython scripts from `firmware_templates/` and validating them.

Templates are Jinja2 with ``StrictUndefined`` (a missing value fails the render). Values
reach the generated code only through the ``py`` filter, which emits a Python literal with
``repr`` after checking it is plain data, so nothing from a profile can inject code.
"""

from __future__ import annotations

import math
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import jinja2

from balloon_cli import __version__
from balloon_cli.errors import BalloonError
from balloon_cli.resources import templates_dir


class FirmwareError(BalloonError):
    """A camera script cannot be rendered or is not valid MicroPython."""


def py_literal(value: Any) -> str:
    """A Python literal for plain data (None, bool, int, finite float, str, bytes, list,
    tuple, dict with str keys), safe to embed in generated code.

    Raises:
        FirmwareError: for anything else (an object could carry arbitrary code via repr).
    """
    if isinstance(value, jinja2.Undefined):
        str(value)  # StrictUndefined raises UndefinedError naming the missing value
    _check_plain(value, "value")
    return repr(value)


def _check_plain(value: Any, where: str) -> None:
    if value is None or isinstance(value, (bool, int, str, bytes)):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise FirmwareError(f"{where} = {value!r} cannot be embedded in a camera script")
        return
    if isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_plain(item, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                raise FirmwareError(f"{where} has a non-string key {key!r}")
            _check_plain(item, f"{where}[{key!r}]")
        return
    raise FirmwareError(f"{where} of type {type(value).__name__} cannot be embedded in a "
                        f"camera script")


def _environment(directory: Path) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(directory)),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["py"] = py_literal
    return env


def render(template: str, *, directory: Path | None = None, **context: Any) -> str:
    """Render ``firmware_templates/<template>`` with `context`.

    Args:
        template: file name, e.g. ``"gains.py.j2"``.
        directory: template directory (default: the one shipped with balloon).
        **context: values the template uses; embed them with ``{{ x|py }}``.

    Raises:
        FirmwareError: unknown template, a value the template needs is missing, or a
            template syntax error.
    """
    env = _environment(directory or templates_dir())
    try:
        return env.get_template(template).render(balloon_version=__version__, **context)
    except jinja2.TemplateNotFound as exc:
        raise FirmwareError(f"camera script template {exc.name} not found in "
                            f"{directory or templates_dir()}",
                            hint="reinstall balloon; the templates ship with it") from None
    except jinja2.UndefinedError as exc:
        raise FirmwareError(f"rendering {template}: {exc.message}") from None
    except jinja2.TemplateSyntaxError as exc:
        raise FirmwareError(f"{template}:{exc.lineno}: template syntax error: {exc.message}") \
            from None


def validate_micropython(source: str, name: str = "main.py") -> None:
    """Compile `source` with mpy-cross, as the camera's MicroPython would parse it.

    Raises:
        FirmwareError: with mpy-cross's message (file, line and the syntax error).
    """
    try:
        import mpy_cross
    except (ImportError, SystemExit):
        raise FirmwareError("mpy-cross is not installed, so the script cannot be validated",
                            hint="pip install mpy-cross") from None
    with tempfile.TemporaryDirectory(prefix="balloon-mpy-") as tmp:
        src = Path(tmp) / name
        src.write_text(source, encoding="utf-8")
        proc = mpy_cross.run(str(src), "-o", os.devnull, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, cwd=tmp)
        _out, err = proc.communicate(timeout=60)
    if proc.returncode != 0:
        message = err.decode("utf-8", "replace").strip().replace(str(src), name)
        lines = [line.strip() for line in message.splitlines() if line.strip()]
        raise FirmwareError(f"{name} is not valid MicroPython: " + " ".join(lines[-2:]))


def read_marker(output: str, marker: str) -> Any:
    """The value a camera script printed as ``<marker> <repr(value)>``; None if absent or torn."""
    from balloon_cli.firmware.linecheck import marked_value

    for line in output.splitlines():
        if line.startswith(marker + " "):
            return marked_value(line, marker)
    return None
