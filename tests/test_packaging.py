"""A non-editable install must carry the templates and example profiles."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

from balloon_cli._native import status as native_status

REPO = Path(__file__).resolve().parents[1]


def test_wheel_ships_templates_profiles_and_kernels(tmp_path: Path):
    """One wheel build: the data files, and the compiled kernels with their hashes, built
    in a scratch directory (the checkout's own build is left alone)."""
    built = REPO / "balloon_cli" / "_native" / "_built.json"
    before = built.read_bytes() if built.exists() else None
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "-w", str(tmp_path), str(REPO)], check=True,
                   capture_output=True)
    (wheel,) = tmp_path.glob("balloon_cli-*.whl")   # the distribution is balloon-cli
    names = set(zipfile.ZipFile(wheel).namelist())
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    metadata = zipfile.ZipFile(wheel).read(meta).decode()
    assert "Name: balloon-cli" in metadata and "License-Expression: MIT" in metadata
    assert "Provides-Extra: plot" in metadata and "Provides-Extra: mixture" in metadata
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    # scikit-learn and matplotlib are extras, not dependencies
    requires = [line for line in metadata.splitlines() if line.startswith("Requires-Dist:")]
    assert not any(("scikit-learn" in r or "matplotlib" in r) and "extra ==" not in r
                   for r in requires)
    assert "balloon_cli/_data/profiles/green.toml" in names
    assert "balloon_cli/_data/firmware_templates/README.md" in names
    assert "balloon_cli/cli/__init__.py" in names
    assert not any(n.startswith("tests/") for n in names)
    for template in (REPO / "firmware_templates").glob("*.j2"):
        assert f"balloon_cli/_data/firmware_templates/{template.name}" in names
    assert (built.read_bytes() if built.exists() else None) == before
    if os.environ.get("BALLOON_NATIVE", "1") != "0":
        shipped = json.loads(zipfile.ZipFile(wheel).read("balloon_cli/_native/_built.json"))
        assert set(shipped) == set(native_status())
        for name in shipped:
            *pkg, mod = name.split(".")
            so = [n for n in names if n.startswith("/".join(["balloon_cli/_native", *pkg,
                                                             mod + "."])) and n.endswith(".so")]
            assert so, name
            if sys.platform.startswith("linux"):  # stripped: no symbol table, no debug info
                data = zipfile.ZipFile(wheel).read(so[0])
                assert b".debug_info" not in data and b".symtab" not in data, so[0]
        assert "-py3-none-any" not in wheel.name  # a platform wheel


def test_resources_resolve_in_a_source_tree():
    from balloon_cli.resources import example_profiles, templates_dir

    assert templates_dir() == REPO / "firmware_templates"
    assert example_profiles()["green"] == REPO / "profiles" / "green.toml"


def test_the_code_runs_on_the_oldest_python_it_claims():
    """requires-python is >= 3.10: no module, function or argument of a later Python
    (record used ``binascii.a2b_base64(strict_mode=)``, new in 3.11, until vermin said so)."""
    import shutil

    import pytest

    vermin = shutil.which("vermin", path=str(Path(sys.executable).parent)) or \
        shutil.which("vermin")
    if vermin is None:
        pytest.skip("vermin is not installed (the test extra has it)")
    meta = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    assert 'requires-python = ">=3.10"' in meta
    targets = [str(REPO / d) for d in ("balloon_cli", "benchmarks", "hatch_build.py")]
    run = subprocess.run([vermin, "-t=3.10-", "--violations", "--no-tips", "--eval-annotations",
                          *targets], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
