"""Files shipped with balloon: camera script templates and example profiles.

In a wheel they live in ``balloon_cli/_data/``; in a source checkout (editable
install) they are the top-level ``firmware_templates/`` and ``profiles/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    installed = _PACKAGE / "_data" / name
    if installed.is_dir():
        return installed
    return _PACKAGE.parent / name


def templates_dir() -> Path:
    """Directory of the Jinja2 camera-script templates (``*.py.j2``)."""
    return _data_dir("firmware_templates")


def example_profiles() -> dict[str, Path]:
    """Example profiles shipped with balloon: name -> path."""
    directory = _data_dir("profiles")
    return {p.stem: p for p in sorted(directory.glob("*.toml"))}
