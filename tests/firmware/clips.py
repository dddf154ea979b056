"""Small clips and profiles for the firmware tests, and the host side of the parity checks."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np

from balloon_cli import profile as profiles
from balloon_cli.firmware.monitor import frame_line_body
from balloon_cli.pipeline import Detector
from balloon_cli.video import open_source

GREY_BGR = (128, 128, 128)
GREEN_BGR = (60, 170, 40)  # inside profiles/green-samples.toml's model, as the Nicla sees it
#: The GC2145 registers at which the emulated sensor leaves the frames unchanged.
IDENTITY_GAINS = profiles.Gains(exposure=0x04E2, global_gain=0x55, pre_gain=64, post_gain=64,
                                r_gain=64, g_gain=64, b_gain=64, saturation=64,
                                saturation_cb=64, saturation_cr=64, contrast=64, luma_offset=0)


def green(*, legacy: bool = False, gains: profiles.Gains | None = None,
          name: str | None = None) -> profiles.Profile:
    """profiles/green-samples.toml (the seed's fit, no highlight stage: the synthetic discs
    here have no highlight) named "green", optionally legacy, with gains or renamed."""
    p = profiles.load_named("green-samples").renamed(name or "green")
    p = dataclasses.replace(p, profile=dataclasses.replace(p.profile, legacy=legacy))
    return p.with_gains(gains) if gains is not None else p


def disc_frame(i: int, size_wh: tuple[int, int], distractors: bool = False,
               glint: bool = False) -> np.ndarray:
    """Frame i: a green disc sweeping over grey; with distractors also a second, smaller
    green disc, a red disc, a white bar, and an occluder that hides the target in frames
    30-49 (the small disc is gone in 38-49 too, so nothing green is left). With glint, a
    white highlight dot on the big disc in two frames of three and on the small disc in
    every frame (what the highlight stage looks for)."""
    w, h = size_wh
    s = w / 320
    f = np.full((h, w, 3), GREY_BGR, np.uint8)
    cx = int(s * (50 + 3.2 * i))
    cy = int(h / 2 + s * 40 * math.sin(i / 7))
    cv2.circle(f, (cx, cy), int(30 * s), GREEN_BGR, -1)
    if glint and i % 3:
        cv2.circle(f, (cx - int(8 * s), cy - int(8 * s)), max(2, int(4 * s)), (250, 250, 250), -1)
    if distractors:
        cv2.rectangle(f, (int(s * 250), int(s * 10)), (int(s * 300), int(s * 40)),
                      (245, 245, 245), -1)
        if not 38 <= i < 50:
            small = (int(s * (260 - 2 * i)), int(s * 190))
            cv2.circle(f, small, int(14 * s), GREEN_BGR, -1)
            if glint:
                cv2.circle(f, small, max(2, int(3 * s)), (250, 250, 250), -1)
        cv2.circle(f, (int(s * 150), int(s * (40 + i))), int(20 * s), (40, 40, 200), -1)
        if 30 <= i < 50:
            top_left, bottom_right = (cx - int(40 * s), 0), (cx + int(40 * s), int(h * 0.7))
            cv2.rectangle(f, top_left, bottom_right, (90, 90, 90), -1)
    return f


def write_mp4(path: Path, n: int, size_wh: tuple[int, int] = (320, 240), **kw) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, size_wh)
    assert writer.isOpened()
    for i in range(n):
        writer.write(disc_frame(i, size_wh, **kw))
    writer.release()
    return path


def write_pngs(directory: Path, n: int, size_wh: tuple[int, int] = (240, 160), **kw) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        cv2.imwrite(str(directory / f"frame_{i + 1:03d}.png"), disc_frame(i, size_wh, **kw))
    return directory


def camera_body(line: str) -> str:
    """A camera line without its check and with dt_ms blanked (the host has no clock)."""
    fields = line.rsplit(",", 1)[0].split(",")
    fields[2] = ""
    return ",".join(fields)


def host_bodies(profile: profiles.Profile, video, source_frames) -> list[str]:
    """The per-frame lines `balloon eval`'s Detector gives for these source frames, in order
    (frame numbers from 0), formatted as the camera formats them (``str()`` = repr)."""
    frames = [frame for _, _, frame in open_source(video)]
    det = Detector(profile)
    out = []
    for n, k in enumerate(source_frames):
        r = det.step(frames[k % len(frames)], n)
        b = r.blob
        out.append(frame_line_body(n, None, r.tracking, r.track_x, r.track_y, r.radius,
                                   None if b is None else (b.x, b.y, b.w, b.h),
                                   None if b is None else b.score))
    return out


def frame_lines(output: str) -> list[str]:
    return [line for line in output.splitlines() if line.startswith("F,")]


# --- two colours, for the robot link's target switching ---------------------------------
PURPLE_BGR = (150, 40, 120)


def two_colour_frame(i: int, size_wh: tuple[int, int] = (240, 160)) -> np.ndarray:
    """Frame i: a green disc crossing left to right in the upper half while a purple one
    crosses right to left in the lower half, on grey."""
    w, h = size_wh
    f = np.full((h, w, 3), GREY_BGR, np.uint8)
    cv2.circle(f, (int(30 + 3 * i), int(h * 0.3)), 18, GREEN_BGR, -1)
    cv2.circle(f, (int(w - 30 - 3 * i), int(h * 0.72)), 18, PURPLE_BGR, -1)
    return f


def write_two_colour_pngs(directory: Path, n: int) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        cv2.imwrite(str(directory / f"frame_{i + 1:03d}.png"), two_colour_frame(i))
    return directory


def two_targets(uart: profiles.Uart | None = profiles.Uart(), usb: bool = True,
                legacy: bool = False) -> profiles.Profile:
    """green() with a second target "purple" (a tight model of PURPLE_BGR as the camera
    sees it) and the UART output on."""
    base = green(legacy=legacy)
    means = Detector(base).measure(np.full((160, 240, 3), PURPLE_BGR, np.uint8)).means
    a, b = means[0][0]
    purple = profiles.Colour(mean=(float(a), float(b)), covariance=((9.0, 0.0), (0.0, 9.0)))
    p = base.with_colour(purple, "purple")
    return dataclasses.replace(p, profile=dataclasses.replace(p.profile, name="balloons"),
                               output=profiles.Output(usb=usb, uart=uart))
