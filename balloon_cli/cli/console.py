"""Terminal output owned by the CLI: rich consoles for stdout and stderr."""

from __future__ import annotations

from rich.console import Console

out = Console(highlight=False, soft_wrap=False)
err = Console(stderr=True, highlight=False, soft_wrap=True)


def error(message: str) -> None:
    """Print the one-line error for a failed command."""
    err.print(f"balloon: error: {message}", markup=False, highlight=False)


def warn(message: str) -> None:
    err.print(f"balloon: warning: {message}", markup=False, highlight=False)
