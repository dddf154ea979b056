"""The detector on the host: measure with imlib (numpy/OpenCV), decide with ``portable/``.

Public API:
    :func:`params_from_profile` — the decision parameters of a profile (a plain dict).
    :class:`Detector` — per-frame ``step(frame) -> FrameResult``.
    :class:`FrameResult`, :class:`ChosenBlob` — what one frame produced.
    :func:`portable_source` — the decision code as one MicroPython text for main.py.
"""

from balloon_cli.pipeline.detector import Detector
from balloon_cli.pipeline.inline import portable_source
from balloon_cli.pipeline.params import params_from_profile
from balloon_cli.pipeline.result import ChosenBlob, FrameResult

__all__ = ["ChosenBlob", "Detector", "FrameResult",
           "params_from_profile", "portable_source"]
