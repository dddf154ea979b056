"""The rendered main.py: golden file, what it embeds, and that a profile cannot inject code."""

from __future__ import annotations

import ast
import dataclasses

import pytest

from balloon_cli import __version__
from balloon_cli import profile as profiles
from balloon_cli.firmware.mainpy import check_micropython_syntax, render_main
from balloon_cli.firmware.templates import FirmwareError
from balloon_cli.pipeline import params_from_profile, portable_source

from .clips import IDENTITY_GAINS, green
from .conftest import GOLDEN

#: golden file -> the profile it pins: the recommended profiles/green.toml (background model
#: and highlight stage), the seed's plain fit, and the robot's two-target UART profile
GOLDENS = {"green_main.py": lambda: profiles.load_named("green"),
           "green_samples_main.py": lambda: green(),
           "balloons_main.py": lambda: profiles.load_named("balloons")}


def _normalise(source: str) -> str:
    # the version changes with every release; the golden pins everything else
    return source.replace(f"balloon {__version__}", "balloon <version>")


@pytest.mark.parametrize("name", sorted(GOLDENS))
def test_golden_main_py(name, update_golden):
    path = GOLDEN / name
    source = _normalise(render_main(GOLDENS[name]()))
    if update_golden:
        path.write_text(source, encoding="utf-8", newline="\n")
    assert path.exists(), f"no golden {path}: run pytest tests/firmware --update-golden"
    assert source == path.read_text(encoding="utf-8"), \
        f"{name} differs from its golden; if the change is intended: pytest --update-golden"


def test_no_orphan_golden_files():
    assert sorted(p.name for p in GOLDEN.iterdir()) == sorted(GOLDENS)


def test_embeds_params_and_the_portable_code_verbatim():
    profile = green()
    source = render_main(profile)
    assert portable_source() in source
    tree = ast.parse(source)
    values = {t.id: node.value for node in tree.body if isinstance(node, ast.Assign)
              for t in node.targets if isinstance(t, ast.Name)}
    assert ast.literal_eval(values["TARGETS"]) == [params_from_profile(profile)]
    assert ast.literal_eval(values["TARGET_NAMES"]) == list(profile.target_names)
    assert ast.literal_eval(values["ACTIVE"]) == 0
    assert ast.literal_eval(values["OUTPUT"]) == {"usb": True, "uart": None}
    assert ast.literal_eval(values["GAINS"]) is None
    assert ast.literal_eval(values["PROFILE"]) == "green"
    assert "getattr(_csi, 'HQVGA')" in source and "cam_fov_wide(True)" in source


def test_isp_block_and_locked_gains_are_written_by_the_template():
    plain = render_main(green())
    for reg in ("write_reg(0x80, 0b01111110)", "write_reg(0x97, 0x88)", "write_reg(0x9D, 0xFF)",
                "write_reg(0xAD, R_GAIN)", "write_reg(0x13, 120)", "write_reg(0xD5, 0)"):
        assert reg in plain
    locked = render_main(green(gains=IDENTITY_GAINS))
    gains = ast.literal_eval(locked.split("\nGAINS = ", 1)[1].split("\n", 1)[0])
    assert gains == {k: getattr(IDENTITY_GAINS, k) for k in IDENTITY_GAINS.__dataclass_fields__}
    assert "if GAINS is not None:\n    cam_lock_gains(GAINS)" in locked


@pytest.mark.parametrize("framesize", sorted(profiles.FRAMESIZES))
def test_every_framesize_renders_and_compiles(framesize):
    p = green(gains=IDENTITY_GAINS)
    p = dataclasses.replace(p, camera=dataclasses.replace(p.camera, framesize=framesize))
    source = render_main(p)
    assert f"getattr(_csi, {framesize!r})" in source
    assert f"'width': {profiles.FRAMESIZES[framesize][0]}," in source


def test_legacy_profile_renders_legacy_params():
    source = render_main(green(legacy=True))
    assert "'legacy': True" in source and "'elongation_max': 0.8" in source


@pytest.mark.parametrize("name", ["o'neil \"quoted\"", "x'); import os; os.remove('main.py'); ('",
                                  "\\\\ back\\slash {{ jinja }} {% raw %}"])
def test_a_profile_name_cannot_inject_code(name):
    source = render_main(green(name=name))
    tree = ast.parse(source)
    names = [node.value for node in tree.body if isinstance(node, ast.Assign)
             and any(isinstance(t, ast.Name) and t.id == "PROFILE" for t in node.targets)]
    assert len(names) == 1 and ast.literal_eval(names[0]) == name
    imports = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
               for alias in node.names}
    assert imports == {"csi", "sensor", "time", "image", "math", "struct"}


def test_syntax_micropython_lacks_is_refused():
    bad = 'x: int = 1\nprint(f"{x}")\ndef g(a, /, b):\n    return a\nprint(1, flush=True)\n'
    problems = check_micropython_syntax(bad, "t.py")
    assert problems == ["t.py:1: annotated assignment", "t.py:2: f-string (absent before "
                        "MicroPython 1.20, i.e. early OpenMV 4.x)",
                        "t.py:3: positional-only parameters",
                        "t.py:5: print(flush=...) is not in MicroPython"]
    assert check_micropython_syntax("def f(:\n", "t.py") == ["t.py:1: syntax error: invalid "
                                                               "syntax"]


def test_rendering_fails_clearly_without_a_colour_model():
    from balloon_cli.errors import ProfileError

    with pytest.raises(ProfileError):
        render_main(profiles.Profile.new("empty"))


def test_render_again_gives_the_same_main_py():
    # (its speed, warm and cold, is benchmarks/bench_flash.py's: a wall-clock bound here
    # would fail on a busy machine)
    first = render_main(green())  # cold: mpy-cross and the templates are loaded once
    assert render_main(green()) == first


def test_invalid_micropython_is_reported(monkeypatch):
    from balloon_cli.firmware import mainpy

    monkeypatch.setattr(mainpy, "portable_source", lambda: "def broken(:\n    pass\n")
    with pytest.raises(FirmwareError, match="main.py uses syntax MicroPython lacks: main.py:"):
        render_main(green())
