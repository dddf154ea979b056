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

from balloon_cli.synth.clip import (
    TRUTH_COLUMNS,
    ProgressCallback,
    SynthReport,
    default_truth_path,
    is_sequence_path,
    truth_row,
    write_clip,
)
from balloon_cli.synth.render import Renderer, SceneObject, Truth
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

__all__ = [
    "BACKGROUNDS", "BALLOON_COLOURS", "OCCLUDER_KINDS", "SCENES", "SIZES", "TRUTH_COLUMNS",
    "ProgressCallback", "Renderer", "Scene", "SceneError", "SceneObject", "SynthReport",
    "Truth", "default_truth_path", "get_scene", "is_sequence_path", "scene_names", "truth_row",
    "write_clip",
]
