"""The one helper every fake module's factory uses (a leaf: the factories import it, the
package's table imports the factories)."""

from __future__ import annotations

import types


def new_module(name: str, doc: str | None = None, **attrs) -> types.ModuleType:
    """A fresh module object `name` holding `attrs` (what a factory returns)."""
    module = types.ModuleType(name, doc)
    module.__dict__.update(attrs)
    return module
