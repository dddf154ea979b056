"""Procedural, deterministic test clips of a foil balloon with exact per-frame truth.

The pieces: :mod:`~balloon_cli.synth.scene` (parameters and the named suite),
:mod:`~balloon_cli.synth.motion` (seeded paths and events), :mod:`~balloon_cli.synth.background`
and :mod:`~balloon_cli.synth.shapes` (drawing), :mod:`~balloon_cli.synth.render` (frames and
truth) and :mod:`~balloon_cli.synth.clip` (mp4 / PNG and the truth CSV).

Example:
    >>> from balloon_cli.synth import Renderer, get_scene
    >>> for frame_bgr, truth in Renderer(get_scene("occlusion"), frames=50):  # doctest: +SKIP
    ...     ...
"""

from balloon_cli.synth.scene import (
    BACKGROUNDS,
    BALLOON_COLOURS,
    OCCLUDER_KINDS,
    SCENES,
    SIZES,
    Scene,
    SceneError,
    get_scene,
    scene_names,
)

# The renderer and the clip writer (numpy, OpenCV) load on first use, so that the scene
# table (what `balloon synth --help` lists) costs nothing heavy.
_LAZY = {"TRUTH_COLUMNS": "clip", "ProgressCallback": "clip", "SynthReport": "clip",
         "default_truth_path": "clip", "is_sequence_path": "clip", "truth_row": "clip",
         "write_clip": "clip", "Renderer": "render", "SceneObject": "render", "Truth": "render"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"balloon_cli.synth.{_LAZY[name]}"), name)
    raise AttributeError(name)


__all__ = [
    "BACKGROUNDS", "BALLOON_COLOURS", "OCCLUDER_KINDS", "SCENES", "SIZES", "TRUTH_COLUMNS",
    "ProgressCallback", "Renderer", "Scene", "SceneError", "SceneObject", "SynthReport",
    "Truth", "default_truth_path", "get_scene", "is_sequence_path", "scene_names", "truth_row",
    "write_clip",
]
