"""The portable decision files as one MicroPython source, for the rendered ``main.py``.

The firmware template embeds :func:`portable_source` verbatim: the files of
:data:`PORTABLE_FILES` in dependency order, with their ``from .x import y`` lines
dropped (all names live in one namespace there; they are unique across files) and
one ``import math`` at the top.
"""

from __future__ import annotations

import ast
from importlib import resources

#: Inline order: every file only uses names of the files before it.
PORTABLE_FILES = ("confidence.py", "blobs.py", "kalman.py", "frame.py")


def portable_files() -> dict[str, str]:
    """The source text of each portable file, by file name (inline order)."""
    pkg = resources.files("balloon_cli.pipeline.portable")
    return {name: pkg.joinpath(name).read_text(encoding="utf-8") for name in PORTABLE_FILES}


def _strip_imports(text: str) -> str:
    tree = ast.parse(text)
    drop: set[int] = set()
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            drop.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    lines = text.splitlines()
    return "\n".join(line for i, line in enumerate(lines, 1) if i not in drop).strip() + "\n"


def portable_source() -> str:
    """All portable decision code as one module text (``import math`` first)."""
    parts = ["# --- balloon portable decisions (generated; edit balloon_cli/pipeline/portable)",
             "import math", ""]
    for name, text in portable_files().items():
        parts.append(f"# --- {name}")
        parts.append(_strip_imports(text))
    return "\n".join(parts)
