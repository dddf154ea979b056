"""The portable decision files stay inside the MicroPython subset and compile with mpy-cross."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from balloon_cli.pipeline import inline
from balloon_cli.pipeline.subset import check_source, top_level_names

PORTABLE_DIR = Path(inline.__file__).parent / "portable"
SIBLINGS = frozenset(Path(n).stem for n in inline.PORTABLE_FILES)
ALL_FILES = sorted(p.name for p in PORTABLE_DIR.glob("*.py"))


def _mpy_cross() -> str:
    exe = Path(sys.executable).parent / "mpy-cross"
    if exe.exists():
        return str(exe)
    import mpy_cross  # a base dependency: a broken install fails, not skips

    return mpy_cross.mpy_cross


def test_every_portable_file_is_listed_for_inlining():
    assert set(ALL_FILES) - {"__init__.py"} == set(inline.PORTABLE_FILES)


@pytest.mark.parametrize("name", ALL_FILES)
def test_portable_file_is_inside_the_subset(name):
    text = (PORTABLE_DIR / name).read_text(encoding="utf-8")
    assert check_source(text, name, SIBLINGS) == []


def test_top_level_names_are_unique_across_files():
    seen: dict[str, str] = {}
    for name, text in inline.portable_files().items():
        for n in top_level_names(text):
            assert n not in seen, f"{n} is defined in {seen.get(n)} and {name}"
            seen[n] = name


def test_inlined_source_is_inside_the_subset_and_runs():
    src = inline.portable_source()
    assert check_source(src, "inlined") == []
    namespace: dict = {}
    exec(compile(src, "inlined", "exec"), namespace)
    assert callable(namespace["decide_frame"]) and callable(namespace["update_confidence"])


@pytest.mark.parametrize("name", [*ALL_FILES, "<inlined>"])
def test_mpy_cross_compiles(name, tmp_path):
    exe = _mpy_cross()
    text = inline.portable_source() if name == "<inlined>" else \
        (PORTABLE_DIR / name).read_text(encoding="utf-8")
    src = tmp_path / ("inlined.py" if name == "<inlined>" else name)
    src.write_text(text, encoding="utf-8")
    out = tmp_path / "out.mpy"
    proc = subprocess.run([exe, "-o", str(out), str(src)], capture_output=True, text=True,
                          timeout=30)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0


@pytest.mark.parametrize("snippet, what", [
    ("import numpy as np\n", "import numpy"),
    ("from __future__ import annotations\n", "from __future__"),
    ("from typing import Any\n", "from typing"),
    ("def f(x: int):\n    return x\n", "annotation on parameter"),
    ("def f(x) -> int:\n    return x\n", "return annotation"),
    ("x: int = 1\n", "annotated assignment"),
    ("def f(x):\n    return f'{x=}'\n", "f-string"),
    ("def f(x):\n    return f'{x:{x}}'\n", "f-string"),
    ("def f(x):\n    if (y := x):\n        return y\n", "walrus"),
    ("def f(x):\n    match x:\n        case 1:\n            return 2\n", "match"),
    ("import dataclasses\n@dataclasses.dataclass\nclass A:\n    pass\n", "decorator"),
    ("def f(x, /):\n    return x\n", "positional-only"),
    ("def f(x):\n    return sorted(x)\n", "'sorted'"),
    ("import math\ny = math.inf\n", "math.inf"),
    ("def f(x):\n    print(x)\n", "'print'"),
    ("class A(dict):\n    pass\n", "base class"),
    ("def f():\n    return lambda: 1\n", "lambda"),
])
def test_checker_refuses(snippet, what):
    problems = check_source(snippet, "x.py", frozenset({"kalman"}))
    assert any(what in p for p in problems), problems


def test_checker_accepts_sibling_import_and_math():
    ok = "import math\nfrom .kalman import predict\n\ndef f(x):\n    return math.sqrt(x) + predict\n"
    assert check_source(ok, "x.py", frozenset({"kalman"})) == []
    assert check_source(ok, "x.py", frozenset()) != []
