"""The camera's ``main.py``: the detector rendered from a profile, validated as MicroPython.

``firmware_templates/main.py.j2`` holds the camera set-up (the sensor shim, the seed's ISP
register block, the locked gains) and the measure-then-decide loop; the decisions are
:func:`balloon_cli.pipeline.portable_source` inlined verbatim and the numbers are
:func:`balloon_cli.pipeline.params_from_profile` embedded with ``repr``. The per-frame line it
prints is described in :mod:`balloon_cli.firmware.monitor`.

Example:
    >>> source = render_main(load_named("green"))      # doctest: +SKIP
    >>> source.count("\\nPARAMS = ")                     # doctest: +SKIP
    1
"""

from __future__ import annotations

import ast
from typing import Any

from balloon_cli.firmware import templates
from balloon_cli.firmware.templates import FirmwareError
from balloon_cli.pipeline import params_from_profile, portable_source
from balloon_cli.profile import Profile

TEMPLATE = "main.py.j2"
#: Version of the per-frame line format (printed in the ``BALLOON-MAIN`` header).
LINE_FORMAT = 1


def main_context(profile: Profile) -> dict[str, Any]:
    """The values ``main.py.j2`` is rendered with (plain data, plus the portable code text).

    Raises:
        ProfileError: the profile has no colour model, or its grid does not fit the frame.
    """
    gains = profile.camera.gains
    profile.require_colour()
    uart = profile.output.uart
    return {
        "profile_name": profile.name,
        "framesize": profile.camera.framesize,
        "fov_wide": bool(profile.camera.fov_wide),
        "gains": None if gains is None else {k: getattr(gains, k)
                                             for k in gains.__dataclass_fields__},
        "target_names": list(profile.target_names),
        "targets": [params_from_profile(profile, i) for i in range(len(profile.targets))],
        "active": profile.active,
        "output": {"usb": bool(profile.output.usb),
                   "uart": None if uart is None else {"bus": uart.bus, "baud": uart.baud,
                                                      "format": uart.format}},
        "portable": portable_source(),
    }


def render_main(profile: Profile) -> str:
    """Render and validate the camera's ``main.py`` for `profile`.

    Args:
        profile: a profile with a ``[colour]`` model.

    Returns:
        The MicroPython source (UTF-8 text, ``\\n`` line ends).

    Raises:
        ProfileError: no colour model, or a grid that cannot divide the frame.
        FirmwareError: the rendered script is not valid MicroPython (mpy-cross), or uses
            syntax the camera's MicroPython lacks (see :func:`check_micropython_syntax`).
    """
    source = templates.render(TEMPLATE, **main_context(profile))
    problems = check_micropython_syntax(source, "main.py")
    if problems:
        raise FirmwareError("main.py uses syntax MicroPython lacks: " + "; ".join(problems[:3]))
    templates.validate_micropython(source, "main.py")
    return source


_REFUSED = {
    ast.JoinedStr: "f-string (absent before MicroPython 1.20, i.e. early OpenMV 4.x)",
    ast.Match: "match statement",
    ast.AnnAssign: "annotated assignment",
}
if hasattr(ast, "TryStar"):
    _REFUSED[ast.TryStar] = "try/except*"


def check_micropython_syntax(source: str, name: str = "main.py") -> list[str]:
    """Constructs CPython accepts but the Nicla's MicroPython (OpenMV 4.x) does not.

    mpy-cross is as new as its wheel, so it accepts some syntax older camera firmware
    rejects; this catches those and a few it lets through that fail at run time.

    Returns:
        ``"name:line: what"`` strings, empty when the source is fine.
    """
    try:
        tree = ast.parse(source, filename=name)
    except SyntaxError as exc:
        return [f"{name}:{exc.lineno}: syntax error: {exc.msg}"]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        for kind, what in _REFUSED.items():
            if isinstance(node, kind):
                found.append((node.lineno, what))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            if node.args.posonlyargs:
                found.append((node.lineno, "positional-only parameters"))
            for arg in node.args.posonlyargs + node.args.args + node.args.kwonlyargs:
                if arg.annotation is not None:
                    found.append((arg.lineno, f"annotation on parameter {arg.arg}"))
        if isinstance(node, ast.FunctionDef) and node.returns is not None:
            found.append((node.lineno, f"return annotation on {node.name}"))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id == "print":
            for kw in node.keywords:
                if kw.arg not in ("sep", "end", "file"):
                    found.append((node.lineno, f"print({kw.arg}=...) is not in MicroPython"))
    return [f"{name}:{line}: {what}" for line, what in sorted(found, key=lambda item: item[0])]
