"""The script's camera set-up: frame size, wide field of view, and white-balance gains."""

from __future__ import annotations

import ast
import re
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.firmware.script_import.consteval import Symbol, Unknown, is_number, show, value_of
from balloon_cli.firmware.script_import.reader import Reader, is_method_call
from balloon_cli.firmware.script_import.scopes import DEFS, nodes

GAIN_NAMES = ("R_GAIN", "G_GAIN", "B_GAIN")
#: The register values the seed's main.py template writes to 0xAD/0xAE/0xAF.
SEED_GAINS = (84, 64, 88)


def read_camera(reader: Reader) -> None:
    """Read the frame size, the field of view and the gains of the script into `reader`."""
    sizes: list[tuple[Any, int]] = []
    fov: list[tuple[Any, int]] = []
    for node in nodes(reader.tree):
        if is_method_call(node, "set_framesize", "framesize") and len(node.args) == 1:
            sizes += [(v, node.lineno) for v in _argument_values(reader, node.args[0],
                                                                 reader.owner_of(node))]
        elif is_method_call(node, "ioctl") and len(node.args) >= 2 \
                and isinstance(node.args[0], ast.Attribute) \
                and node.args[0].attr == "IOCTL_SET_FOV_WIDE":
            fov += [(v, node.lineno) for v in _argument_values(reader, node.args[1],
                                                               reader.owner_of(node))]
    checked: list[tuple[Any, int]] = []
    for value, line in sizes:
        if isinstance(value, Unknown):
            reader.drop("set_framesize()", line, value.reason, "camera.framesize")
        elif isinstance(value, Symbol) and value.attr in profiles.FRAMESIZES:
            checked.append((value.attr, line))
        else:
            reader.drop("set_framesize()", line,
                        f"{show(value)}: a profile's frame size is one of "
                        f"{', '.join(profiles.FRAMESIZES)}", "camera.framesize")
    reader.settle("camera.framesize", "set_framesize()", checked)
    typed = [(reader.typed("camera.fov_wide", "IOCTL_SET_FOV_WIDE", v, line), line)
             for v, line in fov]
    reader.settle("camera.fov_wide", "IOCTL_SET_FOV_WIDE", typed)
    _gains(reader)


def _argument_values(reader: Reader, node: ast.AST, fn: ast.AST | None,
                     depth: int = 0) -> list[Any]:
    """The values an argument expression takes: through a parameter of the enclosing
    function, the arguments of every call of it (or the parameter's default)."""
    scope = reader.scope_of(fn)
    line = getattr(node, "lineno", 0)
    if not (isinstance(node, ast.Name) and isinstance(fn, DEFS) and depth < 4):
        return [value_of(node, scope.env, line)]
    params = fn.args.posonlyargs + fn.args.args
    names = [a.arg for a in params]
    if node.id not in names or scope.rebound(node.id):
        return [value_of(node, scope.env, line)]
    index = names.index(node.id)
    defaults = fn.args.defaults
    first_default = len(params) - len(defaults)
    # a default is evaluated where the def is, an argument where the call is
    home = reader.scope_of(reader.owner_of(fn))
    fallback = ([] if index < first_default else
                [value_of(defaults[index - first_default], home.env, fn.lineno)])
    out: list[Any] = []
    for call in nodes(reader.tree):
        if isinstance(call, ast.Call) and reader.callee(call) is fn:
            arg = _call_arg(call, index, node.id)
            if arg is not None:
                out += _argument_values(reader, arg, reader.owner_of(call), depth + 1)
            else:
                out += fallback
    return out or fallback or [value_of(node, scope.env, line)]


def _call_arg(call: ast.Call, index: int, keyword: str) -> ast.AST | None:
    for kw in call.keywords:
        if kw.arg == keyword:
            return kw.value
    return call.args[index] if len(call.args) > index else None


def template_gains() -> tuple[int, int, int] | None:
    """The R/G/B gains main.py's template writes to 0xAD/0xAE/0xAF (None if not found)."""
    from balloon_cli.resources import templates_dir

    try:
        text = (templates_dir() / "main.py.j2").read_text(encoding="utf-8")
    except OSError:
        return None
    out = []
    for gname in GAIN_NAMES:
        m = re.search(rf"^{gname}\s*=\s*(\d+)\s*$", text, re.MULTILINE)
        if m is None:
            return None
        out.append(int(m.group(1)))
    return (out[0], out[1], out[2])


def _gains(reader: Reader) -> None:
    seen: dict[str, Any] = {}
    for gname in GAIN_NAMES:
        hit = reader.lookup((gname,))
        if hit is None:
            continue
        _n, value, line = hit
        if isinstance(value, Unknown):
            reader.drop(gname, value.line, value.reason)
            continue
        if not is_number(value):
            reader.drop(gname, line, f"{show(value)} is not a number")
            continue
        reader.put(gname, value, line)
        seen[gname] = value
        reader.drop(gname, line,
                    "not importable: a white-balance gain for 0xAD/0xAE/0xAF; [camera.gains] "
                    "holds the 12 locked sensor registers that balloon gains reads")
    if not seen:
        return
    template = template_gains() or SEED_GAINS
    script = tuple(seen.get(g, t) for g, t in zip(GAIN_NAMES, template))
    if script != template:
        reader.notes.append(
            "the script's R/G/B gains " + "/".join(map(show, script)) + " differ from the "
            + "/".join(map(str, template)) + " that main.py writes to 0xAD/0xAE/0xAF: the "
            "camera's colours differ, so balloon flash's main.py will not see what this "
            "script sees (refit the colour, or edit the gains in the script you run)")
