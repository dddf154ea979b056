"""A non-editable install must carry the templates and example profiles."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wheel_ships_templates_and_profiles(tmp_path: Path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "-w", str(tmp_path), str(REPO)], check=True,
                   capture_output=True)
    (wheel,) = tmp_path.glob("balloon-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "balloon_cli/_data/profiles/green.toml" in names
    assert "balloon_cli/_data/firmware_templates/README.md" in names
    assert "balloon_cli/cli/__init__.py" in names
    assert not any(n.startswith("tests/") for n in names)
    for template in (REPO / "firmware_templates").glob("*.j2"):
        assert f"balloon_cli/_data/firmware_templates/{template.name}" in names


def test_resources_resolve_in_a_source_tree():
    from balloon_cli.resources import example_profiles, templates_dir

    assert templates_dir() == REPO / "firmware_templates"
    assert example_profiles()["green"] == REPO / "profiles" / "green.toml"
