"""The script's source: read from a file (or given as text) and parsed, never run."""

from __future__ import annotations

import ast
import os
from pathlib import Path

from balloon_cli.errors import ProfileError


class ScriptImportError(ProfileError):
    """A script cannot be imported: unreadable, not Python, or without a colour model."""


def read_source(path_or_text: str | os.PathLike[str]) -> tuple[str, str]:
    """(source text, origin): a path (PathLike, or a str without a newline) or the text."""
    if isinstance(path_or_text, str) and "\n" in path_or_text:
        return path_or_text, "<string>"
    path = Path(path_or_text)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScriptImportError(f"script {path} not found",
                                hint="pass the OpenMV script, e.g. detection.py") from None
    except OSError as exc:
        raise ScriptImportError(f"cannot read script {path}: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8-sig"), str(path)
    except UnicodeDecodeError as exc:
        raise ScriptImportError(f"{path}: not a Python script (not UTF-8 text, byte "
                                f"{exc.start})") from None


def parse_script(source: str, origin: str = "<string>") -> ast.Module:
    """Parse `source` as Python; a ScriptImportError names the line of a syntax error."""
    try:
        return ast.parse(source, filename=origin)
    except SyntaxError as exc:
        where = f"{origin}:{exc.lineno}" if exc.lineno else origin
        raise ScriptImportError(f"{where}: not a Python script: {exc.msg}",
                                hint="import the OpenMV script itself (detection.py)") from None
    except ValueError as exc:  # e.g. NUL bytes
        raise ScriptImportError(f"{origin}: not a Python script: {exc}") from None
