"""A soak test of `balloon sample`: 20,000 frames over an emulated link that drops, flips and
inserts 1 % of its bytes each. Every row saved is right, and every frame lost is counted.

The truth is known twice over: the bytes the emulated camera wrote (captured before the link's
faults) say what it sent for each frame, and the video is 64 frames of one colour each, so the
host computes every cell's (a, b) itself (RGB565, then the camera's LAB table), frame after
frame in the video's order."""

from __future__ import annotations

import csv
import time
from pathlib import Path

import cv2
import numpy as np

from balloon_cli import profile as profiles
from balloon_cli.device import open_transport
from balloon_cli.device.emulator import faults as faults_module
from balloon_cli.errors import DeviceError
from balloon_cli.firmware.sample import CELLS, ROW, SIDES, CsvRecorder, parse_frame_line, run_sampling
from balloon_cli.firmware.linecheck import line_crc
from balloon_cli.imlib.lab import bgr888_to_rgb565, rgb565_to_lab

from .test_record import NEUTRAL_GAINS

FRAMES = 20_000
FAULTS = "drop=0.01&corrupt=0.01&garbage=0.01"
#: Seeds tried in turn. The raw REPL's own bytes have no check: at 1 % faults the script's
#: upload (the raw-paste flow control, the camera's "OK") fails for some seeds, and for some the
#: end of the output (\x04 \x04 >) is hit, so the session ends in a timeout and the host cannot
#: know how many frames came after the last intact line. The first seed whose session starts
#: and ends cleanly is the soak.
SEEDS = range(1, 41)


def colours() -> list[tuple[int, int, int]]:
    """64 BGR colours with distinct (a, b): a hue wheel at two saturations and values."""
    out = []
    for k in range(64):
        hsv = np.uint8([[[(k * 180 // 32) % 180, 255 if k < 32 else 150, 230 if k < 32 else 190]]])
        out.append(tuple(int(v) for v in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0]))
    return out


def test_twenty_thousand_frames_over_a_faulty_link(tmp_path: Path, monkeypatch):
    palette = colours()
    video = tmp_path / "video"
    video.mkdir()
    for k, bgr in enumerate(palette):
        cv2.imwrite(str(video / f"image_{k:04d}.png"), np.full((160, 240, 3), bgr, np.uint8))
    lab = rgb565_to_lab(bgr888_to_rgb565(np.array([palette], np.uint8)))[0]
    host_ab = [(int(a), int(b)) for _, a, b in lab.tolist()]
    assert len(set(host_ab)) == 64          # each frame of the video is told apart by (a, b)

    written: dict[int, tuple[faults_module.Faults, bytearray]] = {}
    apply = faults_module.FaultInjector.apply

    def spy(self, data):   # the bytes the camera wrote, before the link's faults
        written.setdefault(id(self), (self.faults, bytearray()))[1].extend(data)
        return apply(self, data)

    monkeypatch.setattr(faults_module.FaultInjector, "apply", spy)
    profile = profiles.Profile.new("soak").with_gains(NEUTRAL_GAINS)  # colours as they are
    tried = []
    for seed in SEEDS:
        out = tmp_path / f"soak-{seed}.csv"
        written.clear()
        started = time.monotonic()
        try:
            with open_transport(f"emu://nicla?video={video}&fps=100&{FAULTS}&seed={seed}",
                                timeout=2.0) as transport:
                run = run_sampling(transport, profile, "center", CsvRecorder(out),
                                   frames=FRAMES)
        except DeviceError:
            tried.append((seed, "no raw REPL", time.monotonic() - started))
            continue
        if run.frames and run.stopped == "done":
            break
        tried.append((seed, f"{run.stopped} after {run.frames} frames",
                      time.monotonic() - started))
    else:
        raise AssertionError(f"no seed of {SEEDS} ran the sampler from start to end")
    seconds = time.monotonic() - started
    stream = max((bytes(b) for f, b in written.values() if f.seed == seed and f.active), key=len)

    # what the camera sent: FRAMES lines, each the host's (a, b) of the next video frame
    truth = {f.frame: f for f in (parse_frame_line(x, "crc32")   # the camera's binascii.crc32
                                  for x in stream.decode("latin-1").split("\n"))
             if f is not None}
    assert sorted(truth) == list(range(FRAMES))
    first = host_ab.index(truth[0].ab[0])
    for n, f in truth.items():
        assert f.ab == (host_ab[(first + n) % 64],) * CELLS, n

    # what was saved: only frames that arrived intact, every value right
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    by_frame: dict[int, list[dict]] = {}
    for row in rows:
        by_frame.setdefault(int(row["frame"]), []).append(row)
    assert len(rows) == run.rows == CELLS * run.frames == CELLS * len(by_frame)
    col = SIDES["center"]
    wrong = 0
    for n, cells in by_frame.items():
        f = truth[n]
        expected = [(str(a), str(b), str(n), str(ROW + i // 3 - 1), str(col + i % 3 - 1),
                     "center", f"{f.t_ms / 1000:.3f}") for i, (a, b) in enumerate(f.ab)]
        wrong += [tuple(r.values()) for r in cells] != expected
    assert wrong == 0
    # every frame is saved or counted as lost; most were lost (about 3 % of bytes hit each)
    assert run.frames + run.lost == FRAMES, (run.frames, run.lost, run.stopped, run.error)
    assert run.garbled > FRAMES // 2 and run.frames > 500
    print(f"\nsoak: seed {seed}, {FRAMES} frames, {len(stream)} bytes sent, {run.frames} saved, "
          f"{run.lost} lost, {run.garbled} garbled lines, {seconds:.1f} s; seeds tried before: "
          + (", ".join(f"{k} ({why}, {t:.1f} s)" for k, why, t in tried) or "none"))


def _line(n: int) -> bytes:
    body = "S," + ",".join(str(v) for v in [n, 10 * n] + [-20, 15] * CELLS)
    return f"{body},{line_crc(body)}".encode()


def test_lost_frames_are_counted_by_the_cameras_frame_numbers(tmp_path: Path, monkeypatch):
    """A garbled line is not one lost frame: a lost newline merges two lines into one, an
    inserted one splits a line in two. The camera's frame counter (and its final count, or
    `frames` when its script ran to the end) says how many were lost."""
    from balloon_cli.firmware import sample as sample_module

    merged = _line(3)[:40] + _line(4)[30:]               # frames 3 and 4: one garbled line
    split = [_line(6)[:50], _line(6)[50:]]                # frame 6: two garbled lines
    cases = {  # what arrives, how the session ended, requested frames -> (saved, lost)
        "done": ([_line(0), _line(1), _line(2), merged, _line(5), *split, _line(7)],
                 "done", 9, (5, 4)),   # frame 8 lost too: the script sent 9
        "done-line": ([_line(0), merged, _line(5), b"BALLOON-DONE 8"], "disconnected", 9,
                      (2, 6)),
        "cut-after-a-torn-line": ([_line(0), _line(1), _line(2)[:20]], "disconnected", 0,
                                  (2, 1)),
    }
    for name, (lines, stopped, frames, want) in cases.items():
        def fake_stream(transport, script, on_line, keep_output=True):
            for text in [b"BALLOON-SAMPLE {'check': 'crc16'}"] + lines:
                on_line(text)
            return stopped, None

        monkeypatch.setattr(sample_module, "stream_script", fake_stream)
        run = run_sampling(None, profiles.Profile.new("x"), "center",
                           CsvRecorder(tmp_path / f"{name}.csv"), frames=frames)
        assert (run.frames, run.lost) == want, name
