"""The `balloon` command line: a thin client of the library.

Each command module parses its options, calls one core function and renders
the result; :mod:`balloon_cli.cli.app` holds the one error funnel.
"""

from __future__ import annotations

import sys

from balloon_cli.cli.app import app

# Command modules register themselves on `app` when imported.
from balloon_cli.cli import device as _device  # noqa: E402,F401
from balloon_cli.cli import doctor as _doctor  # noqa: E402,F401
from balloon_cli.cli import eval as _eval  # noqa: E402,F401
from balloon_cli.cli import fit as _fit  # noqa: E402,F401
from balloon_cli.cli import flash as _flash  # noqa: E402,F401
from balloon_cli.cli import profile as _profile  # noqa: E402,F401
from balloon_cli.cli import record as _record  # noqa: E402,F401
from balloon_cli.cli import synth as _synth  # noqa: E402,F401
from balloon_cli.cli import tune as _tune  # noqa: E402,F401
from balloon_cli.cli import view as _view  # noqa: E402,F401

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point."""
    sys.exit(app())
