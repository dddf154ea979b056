"""Profile names and paths: ``--profile green`` is ``./profiles/green.toml``, or the example
shipped with balloon."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from balloon_cli.errors import ProfileError
from balloon_cli.profile.model import Profile
from balloon_cli.profile.toml import load

log = logging.getLogger(__name__)


def profiles_dir() -> Path:
    """Where ``--profile NAME`` looks first: ``./profiles``."""
    return Path.cwd() / "profiles"


def resolve(name_or_path: str | os.PathLike[str], *, for_writing: bool = False) -> Path:
    """Map ``--profile`` to a file.

    ``green`` means ``./profiles/green.toml``; anything with a path separator or a
    ``.toml`` suffix is a path. When reading, a bare name missing from ``./profiles``
    falls back to the example profiles shipped with balloon.
    """
    text = os.fspath(name_or_path)
    if not text:
        raise ProfileError("empty profile name", hint="pass --profile NAME or a path to a .toml")
    if os.sep in text or (os.altsep and os.altsep in text) or text.endswith(".toml"):
        return Path(text)
    local = profiles_dir() / f"{text}.toml"
    if for_writing or local.exists():
        log.info("profile %r is %s", text, local)
        return local
    from balloon_cli.resources import example_profiles

    shipped = example_profiles()
    if text in shipped:
        log.info("profile %r is the example shipped with balloon: %s (none in %s)", text,
                 shipped[text], profiles_dir())
        return shipped[text]
    known = sorted({p.stem for p in profiles_dir().glob("*.toml")} | set(shipped))
    raise ProfileError(f"profile {text!r} not found in {profiles_dir()}",
                       hint="known profiles: " + (", ".join(known) if known else "none") +
                            "; create one with: balloon fit SAMPLES.csv -o " + text)


def load_named(name_or_path: str | os.PathLike[str]) -> Profile:
    """:func:`resolve` then :func:`load`."""
    return load(resolve(name_or_path))
