"""The host detector: measure with imlib, decide with the portable code, frame by frame."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any, NamedTuple

from numpy.typing import NDArray

from balloon_cli.pipeline.measure import CellMeans, MaskBlobs, box_l_stats, sensor_frame
from balloon_cli.pipeline.decisions import Kernels, choose_kernels
from balloon_cli.pipeline.float32 import float32_modules, to_float32, to_float64
from balloon_cli.pipeline.params import params_from_profile
from balloon_cli.pipeline.portable.kalman import KalmanState
from balloon_cli.pipeline.result import ChosenBlob, FrameResult, build
from balloon_cli.profile import Profile

log = logging.getLogger(__name__)


class Measured(NamedTuple):
    """:meth:`Detector.measure` of one frame."""

    #: grid_rows rows of grid_cols (a, b) cell means, as the decisions read them: nested
    #: tuples of integer-valued floats from the compiled kernel (shared with the previous
    #: frame's where unchanged), nested lists of ints from the pure path.
    means: Sequence[Sequence[Sequence[int]]]
    #: the input's (width, height) when it was resized, else None.
    resized_from: tuple[int, int] | None
    #: the frame at the profile's resolution (BGR or RGB565), kept only when the profile's
    #: second stage reads pixels of the chosen blob's box (``highlight_min`` or
    #: ``l_mean_max`` > 0), else None.
    sensor: NDArray[Any] | None = None


class Detector:
    """The camera's detector, offline: one :meth:`step` per frame, state kept between.

    Args:
        profile: a profile with a colour model; its ``camera.framesize`` sets the
            resolution frames are processed at.
        board: LAB variant (:mod:`balloon_cli.imlib.lab`); default: the one of the
            profile's ``camera.board`` (the Nicla Vision's float path, ``"nicla"``).
        kernels: ``auto`` (default: every compiled kernel that is built), ``compiled``
            (all, or RuntimeError), ``pure`` (the ``.py`` decisions and numpy measuring),
            or a :class:`~balloon_cli.pipeline.decisions.Kernels`; results are identical.
        float32: decide in single precision, as the Nicla's MicroPython does
            (:mod:`balloon_cli.pipeline.float32`; pure Python, several times slower).
        target: the colour target to look for (name or id; None: the profile's active
            one); :meth:`select_target` switches, as the robot's ``T<id>`` command does.

    Example:
        >>> det = Detector(profile)                       # doctest: +SKIP
        >>> r = det.step(frame_bgr)                       # doctest: +SKIP
        >>> r.tracking, r.track_xy                        # doctest: +SKIP
        (True, (118.4, 80.2))
    """

    def __init__(self, profile: Profile, *, board: str | None = None,
                 kernels: str | Kernels = "auto", float32: bool = False,
                 target: str | int | None = None) -> None:
        self.profile = profile
        board = board or profile.camera.board_info.lab
        self.kernels = kernels if isinstance(kernels, Kernels) else choose_kernels(kernels)
        self.float32 = bool(float32)
        self._mods = self._decisions()
        self._use_target(target)
        self.resolution_wh: tuple[int, int] = (self.params["width"], self.params["height"])
        log.info("detector: profile %r, target %r, %dx%d, %s kernels%s, LAB %s",
                 profile.name, profile.targets[self.target].name, *self.resolution_wh,
                 "compiled" if self.kernels.compiled else "pure-Python",
                 ", float32 decisions" if self.float32 else "", board)
        native = self.kernels.native
        self._means = CellMeans(self.params["grid_rows"], self.params["grid_cols"], board,
                                native=native)
        self._blobs = MaskBlobs(self.params, native=native)
        self._board = board
        self.reset()

    def _use_target(self, target: str | int | None) -> None:
        self.target: int = self.profile.target_index(target)
        self.params: dict[str, Any] = params_from_profile(self.profile, self.target)
        # What the decisions read: the same numbers, as float32 on the float32 path.
        self._dparams = to_float32(self.params) if self.float32 else self.params

    def select_target(self, target: str | int) -> None:
        """Look for another colour target from the next frame on, as main.py does when the
        robot sends ``T<id>``: the confidence grid and the track start afresh (the frame
        count goes on). Selecting the current target changes nothing."""
        index = self.profile.target_index(target)
        if index == self.target:
            return
        next_index = self._next_index
        self._use_target(index)
        self.reset()
        self._next_index = next_index

    def _decisions(self) -> Any:
        return float32_modules() if self.float32 else self.kernels.decisions

    @property
    def compiled(self) -> bool:
        """True when the compiled decisions, cell means, cell mask and find_blobs all run."""
        return not self.float32 and self.kernels.compiled

    def __getstate__(self) -> dict[str, Any]:  # picklable: modules are looked up again
        state = self.__dict__.copy()
        del state["_mods"]
        state["kernels"] = "auto" if self.kernels.native else "pure"
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.kernels = choose_kernels(state["kernels"])
        self._mods = self._decisions()

    def _confidence_rows(self) -> tuple[tuple[float, ...], ...]:
        if self.float32:
            return tuple(tuple(to_float64(v) for v in row) for row in self.confidence)
        return tuple(map(tuple, self.confidence))

    def reset(self) -> None:
        """Forget the confidence grid and the track (as after a camera restart)."""
        self.confidence: list[list[float]] = self._mods.confidence.new_confidence_grid(
            self._dparams)
        self.state: KalmanState = self._mods.kalman.kf_new(self._dparams)
        self._next_index = 0

    def measure(self, frame: NDArray[Any]) -> Measured:
        """The per-pixel half of :meth:`step`: the frame at the profile's resolution and
        its cell means. The result depends on the frame alone (the only memory is each
        thread's previous frame, to skip unchanged cells), so it may run ahead in another
        thread (``balloon eval`` does it in the reading thread); pass the result to
        :meth:`step` as ``measured``.

        Raises:
            VideoError: for a frame of unusable shape or dtype.
        """
        p = self.params
        sensor, resized = sensor_frame(frame, self.resolution_wh, (p["grid_rows"], p["grid_cols"]),
                                       native=self.kernels.native)
        return Measured(self._means(sensor), resized,
                        sensor if p["highlight_min"] > 0 or p["l_mean_max"] > 0 else None)

    def step(self, frame: NDArray[Any] | None, index: int | None = None, *,
             measured: Measured | None = None) -> FrameResult:
        """Run one frame.

        Args:
            frame: (H, W, 3) uint8 BGR or (H, W) uint16 RGB565 frame; BGR frames of
                another size are resized (``cv2.INTER_AREA``) to the profile's. May be
                None when `measured` is given.
            index: the frame's number (default: counted from 0).
            measured: :meth:`measure` of this frame, when it was already taken.

        Returns:
            The frame's :class:`FrameResult`.

        Raises:
            VideoError: for a frame of unusable shape or dtype.
        """
        if index is None:
            index = self._next_index
        self._next_index = index + 1
        if measured is None:
            if frame is None:
                raise ValueError("step() needs a frame or its measure()")
            measured = self.measure(frame)
        means, resized, sensor = measured
        d = self._dparams
        if self.float32:  # the camera's means are ints; its blob shape measures float32
            means = [[(int(a), int(b)) for a, b in row] for row in means]
        filled = self._mods.confidence.update_confidence(self.confidence, means, d)
        blobs, tuples = self._blobs.blobs_and_tuples(filled)
        if self.float32:
            tuples = to_float32(tuples)
        highlight = None
        if sensor is not None:
            board, native = self._board, self.kernels.native

            def highlight(blob: Sequence[int]) -> tuple[int, int]:
                return box_l_stats(sensor, blob, board, native=native)
        self.state, (i, score, tx, ty, radius) = self._mods.frame.decide_frame(
            self.confidence, self.state, tuples, d, highlight)
        if self.float32:
            score, tx, ty, radius = (to_float64(v) for v in (score, tx, ty, radius))
        chosen = None
        if i >= 0:
            b = blobs[i]
            chosen = build(ChosenBlob, x=b.x, y=b.y, w=b.w, h=b.h, cx=b.cx, cy=b.cy,
                           pixels=b.pixels, score=float(score))
        return build(FrameResult, index=index, detected=chosen is not None, blob=chosen,
                     tracking=self.state.tracking, track_x=tx, track_y=ty, radius=radius,
                     filled=tuple(filled), confidence_rows=self._confidence_rows(),
                     n_blobs=len(blobs), resized_from=resized)
