"""`balloon gains`: read the GC2145's settled gain and exposure registers into a profile.

The camera runs ``firmware_templates/gains.py.j2``: auto white balance and auto exposure
on for `settle_s`, both frozen for `lock_s`, then the registers are read directly (the
OpenMV gain/exposure getters raise on this sensor). The values go into ``[camera.gains]``
so `balloon sample` and the deployed detector can lock them.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from balloon_cli import profile as profiles
from balloon_cli.errors import DeviceError
from balloon_cli.firmware import templates
from balloon_cli.fsio import atomic_write_text

MARKER = "BALLOON-GAINS"


def render_script(profile: profiles.Profile, *, settle_s: float = 2.0,
                  lock_s: float = 2.0) -> str:
    """The camera script (validated MicroPython)."""
    source = templates.render("gains.py.j2", framesize=profile.camera.framesize,
                              fov_wide=profile.camera.fov_wide, settle_ms=int(settle_s * 1000),
                              lock_ms=int(lock_s * 1000))
    templates.validate_micropython(source, "gains.py")
    return source


def read_gains(transport, profile: profiles.Profile, *, settle_s: float = 2.0,
               lock_s: float = 2.0) -> profiles.Gains:
    """Run the gains script on the camera and return the register values it read.

    Raises:
        DeviceError: the script failed on the camera, or its answer was missing or garbled.
    """
    script = render_script(profile, settle_s=settle_s, lock_s=lock_s)
    timeout = max(transport.timeout, settle_s + lock_s + 10)
    output = transport.exec(script, timeout=timeout).decode("utf-8", "replace")
    values = templates.read_marker(output, MARKER)
    if not isinstance(values, dict):
        raise DeviceError("the camera did not report its gains",
                          hint="the link may be noisy; run balloon gains again")
    names = [f.name for f in dataclasses.fields(profiles.Gains)]
    try:
        return profiles.Gains(**{name: values[name] for name in names})
    except (KeyError, profiles.ProfileError) as exc:
        raise DeviceError(f"the camera reported unusable gains: {exc}",
                          hint="run balloon gains again") from None


def store_gains(target: str | os.PathLike[str], gains: profiles.Gains,
                *, name: str | None = None) -> tuple[Path, profiles.Profile, bool]:
    """Write `gains` into ``[camera.gains]`` of a profile (created if missing).

    Only ``[camera]`` changes in an existing profile; its other sections and comments stay.

    Returns:
        (path, the profile as written, whether it was created).
    """
    path = Path(target)
    if path.exists():
        existing = profiles.load(path)
        new = existing.with_gains(gains)
        text = profiles.replace_section_text(path.read_text(encoding="utf-8"), new, "camera",
                                             origin=str(path))
        created = False
    else:
        new = profiles.Profile.new(name or path.stem).with_gains(gains)
        text = profiles.dumps(new)
        created = True
    atomic_write_text(path, text)
    return path, new, created
