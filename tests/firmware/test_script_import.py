"""`balloon profile import`: the seed's detection.py read into a legacy profile, never run.

The proof is the point: SCRIPT below is a complete OpenMV tracker in the shape of the seed's
detection.py (our own text, written from reference/seed-algorithm.md, quirks included: the
duplicated confidence add, the prediction reported before the correction, the lock boost on
nothing, the tracker starting at (0, 0)). It runs in the emulated camera and prints one line
per frame, in the camera's per-frame format (``F,n,,trk,x,y,r,bx,by,bw,bh,score``). The profile
:func:`import_script` reads from it, run by `balloon eval`'s Detector over the very video
frames the script saw, prints the same line, character for character, frame for frame; also
for the edits a team plausibly made to it. Values the importer cannot know stay default and
are listed, never guessed.
"""

from __future__ import annotations

import csv
import dataclasses
import json

import pytest

from balloon_cli import profile as profiles
from balloon_cli.errors import BalloonError, ProfileError
from balloon_cli.firmware.script_import import ScriptImportError, import_script
from balloon_cli.firmware.sim import run_script
from balloon_cli.pipeline import params_from_profile
from balloon_cli.scoring.eval import evaluate

from .clips import host_bodies

FPS = 10.0

#: The seed's shape: tuned constants at module level, GAUSSIAN_INFO and the grid inside
#: run_detection(), the sampler with its own 21 x 28 grid, the camera set-up in the main block.
SCRIPT = '''\
# detection.py: colour-balloon tracker for the Arduino Nicla Vision (OpenMV 4.x).
import sensor, image, time, math

sampling_position = "off"  # "left", "center", "right" or "off"

# white-balance gains written to 0xAD/0xAE/0xAF
R_GAIN = 84
G_GAIN = 64
B_GAIN = 88

SENSITIVITY = 2.7  # 1.5 .. 3.0: higher accepts looser colour matches
CONFIDENCE_THRESHOLD = 0.35 * (1.0 / SENSITIVITY)
DECAY = 0.7  # how fast a cell's confidence fades

MAX_COV_TRACE = 400  # the tracker lets go above this uncertainty
DT = 0.025
Q = 3.0
R = 10.0
VEL_ALPHA = 0.6
VEL_DECAY = 0.98
POS_SMOOTH_ALPHA = 0.8


def mat_mul(a, b):
    out = []
    for i in range(len(a)):
        row = []
        for j in range(len(b[0])):
            acc = 0
            for k in range(len(b)):
                acc += a[i][k] * b[k][j]
            row.append(acc)
        out.append(row)
    return out


def mat_add(a, b):
    return [[a[i][j] + b[i][j] for j in range(len(a[0]))] for i in range(len(a))]


def mat_sub(a, b):
    return [[a[i][j] - b[i][j] for j in range(len(a[0]))] for i in range(len(a))]


def transpose(a):
    return [[a[i][j] for i in range(len(a))] for j in range(len(a[0]))]


def eye(n):
    return [[1 if i == j else 0 for j in range(n)] for i in range(n)]


def inv2(m):
    det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    return [[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]]


class Tracker:
    def __init__(self):
        self.X = [[0], [0], [0], [0]]
        self.P = eye(4)
        self.A = [[1, 0, DT, 0], [0, 1, 0, DT], [0, 0, 1, 0], [0, 0, 0, 1]]
        self.H = [[1, 0, 0, 0], [0, 1, 0, 0]]
        self.Qn = [[Q if i == j else 0 for j in range(4)] for i in range(4)]
        self.Rn = [[R, 0], [0, R]]
        self.sx = None
        self.sy = None
        self.tracking = False

    def predict(self):
        self.X = mat_mul(self.A, self.X)
        self.P = mat_add(mat_mul(mat_mul(self.A, self.P), transpose(self.A)), self.Qn)
        self.X[2][0] *= VEL_DECAY
        self.X[3][0] *= VEL_DECAY
        x, y = self.X[0][0], self.X[1][0]
        if self.sx is None:
            self.sx, self.sy = x, y
        else:
            self.sx = POS_SMOOTH_ALPHA * x + (1 - POS_SMOOTH_ALPHA) * self.sx
            self.sy = POS_SMOOTH_ALPHA * y + (1 - POS_SMOOTH_ALPHA) * self.sy
        if self.P[0][0] + self.P[1][1] > MAX_COV_TRACE:
            self.tracking = False
            self.X = [[0], [0], [0], [0]]
            self.P = eye(4)

    def correct(self, zx, zy):
        Ht = transpose(self.H)
        S = mat_add(mat_mul(mat_mul(self.H, self.P), Ht), self.Rn)
        K = mat_mul(mat_mul(self.P, Ht), inv2(S))
        Y = mat_sub([[zx], [zy]], mat_mul(self.H, self.X))
        x0, y0 = self.X[0][0], self.X[1][0]
        self.X = mat_add(self.X, mat_mul(K, Y))
        self.P = mat_mul(mat_sub(eye(4), mat_mul(K, self.H)), self.P)
        vx = (self.X[0][0] - x0) / DT
        vy = (self.X[1][0] - y0) / DT
        self.X[2][0] = VEL_ALPHA * vx + (1 - VEL_ALPHA) * self.X[2][0]
        self.X[3][0] = VEL_ALPHA * vy + (1 - VEL_ALPHA) * self.X[3][0]
        self.tracking = True

    def position(self):
        return int(self.sx), int(self.sy)

    def radius(self):
        return int(math.sqrt(self.P[0][0] + self.P[1][1]))


def init_balloon_sensor(r_gain, g_gain, b_gain, framesize=sensor.HQVGA):
    sensor.reset()
    sensor.set_pixformat(sensor.RGB565)
    sensor.ioctl(sensor.IOCTL_SET_FOV_WIDE, True)
    sensor.set_framesize(framesize)
    sensor.skip_frames(time=1000)
    sensor.__write_reg(0xfe, 0)
    sensor.__write_reg(0x80, 0b01111110)
    sensor.__write_reg(0x81, 0b01010100)
    sensor.__write_reg(0x82, 0b00000100)
    sensor.__write_reg(0x9a, 0b00001111)
    sensor.skip_frames(2)
    sensor.__write_reg(0xfe, 2)
    sensor.__write_reg(0x90, 0b11101101)
    sensor.__write_reg(0x91, 0b11000000)
    sensor.__write_reg(0x96, 0b00001100)
    sensor.__write_reg(0x97, 0x88)
    sensor.__write_reg(0x9b, 0b00100010)
    sensor.__write_reg(0xfe, 0)
    sensor.skip_frames(2)
    sensor.__write_reg(0xfe, 1)
    sensor.__write_reg(0x9a, 0b11110111)
    sensor.__write_reg(0x9d, 0xff)
    sensor.__write_reg(0xfe, 0)
    sensor.skip_frames(2)
    sensor.set_auto_whitebal(False)
    sensor.set_auto_exposure(False)
    sensor.__write_reg(0xfe, 0)
    sensor.__write_reg(0xb3, 64)
    sensor.__write_reg(0xb4, 64)
    sensor.__write_reg(0xb5, 64)
    sensor.__write_reg(0xad, int(r_gain))
    sensor.__write_reg(0xae, int(g_gain))
    sensor.__write_reg(0xaf, int(b_gain))
    sensor.skip_frames(2)
    sensor.set_auto_exposure(True)
    sensor.__write_reg(0xfe, 1)
    sensor.__write_reg(0x13, 120)
    sensor.__write_reg(0xfe, 0)
    sensor.skip_frames(2)
    sensor.__write_reg(0xfe, 2)
    sensor.__write_reg(0xd0, 72)
    sensor.__write_reg(0xd1, 56)
    sensor.__write_reg(0xd2, 56)
    sensor.__write_reg(0xd3, 40)
    sensor.__write_reg(0xd5, 0)
    sensor.__write_reg(0xfe, 0)
    sensor.skip_frames(2)


def run_ab_sampling():
    N_ROWS, N_COLS = 21, 28
    img = sensor.snapshot()
    cw, ch = img.width() // N_COLS, img.height() // N_ROWS
    col = {"left": N_COLS // 6, "center": N_COLS // 2, "right": (5 * N_COLS) // 6}[sampling_position]
    while True:
        img = sensor.snapshot()
        for r in range(N_ROWS // 2 - 1, N_ROWS // 2 + 2):
            cells = []
            for c in range(col - 1, col + 2):
                s = img.get_statistics(roi=(c * cw, r * ch, cw, ch))
                cells.append("(%d, %d)" % (round(s.a_mean()), round(s.b_mean())))
            print(", ".join(cells) + ",")
        time.sleep_ms(20)


def run_detection():
    GAUSSIAN_INFO = "[-23.083288983501863, 15.278960439950328] , [[0.06648995130456438, 0.03894668705062418], [0.03894668705062418, 0.04080686043173657]]"
    head, tail = GAUSSIAN_INFO.split(", [[")
    mean = [float(v) for v in head.strip().strip("[]").split(",")]
    P = [[float(v) for v in row.split(",")] for row in tail.rstrip("]").split("], [")]

    def confidence(a, b):
        da = a - mean[0]
        db = b - mean[1]
        m = da * (P[0][0] * da + P[0][1] * db) + db * (P[1][0] * da + P[1][1] * db)
        return 1 / (1 + 0.5 * m + 0.125 * m * m)

    tracker = Tracker()
    W = sensor.width()
    H = sensor.height()
    N_ROWS, N_COLS = 12, 18
    CELL_W = W // N_COLS
    CELL_H = H // N_ROWS
    cell_confidence = [[0.0 for _ in range(N_COLS)] for _ in range(N_ROWS)]
    clock = time.clock()
    n = 0
    while True:
        clock.tick()
        img = sensor.snapshot()
        mask = image.Image(W, H, sensor.GRAYSCALE)
        mask.clear()
        for row in range(N_ROWS):
            for col in range(N_COLS):
                x = col * CELL_W
                y = row * CELL_H
                s = img.get_statistics(roi=(x, y, CELL_W, CELL_H))
                conf = confidence(s.a_mean(), s.b_mean())
                if conf > CONFIDENCE_THRESHOLD:
                    cell_confidence[row][col] = min(cell_confidence[row][col] + conf, 1.0)
                    cell_confidence[row][col] = min(cell_confidence[row][col] + conf, 1.0)
                    mask.draw_rectangle(x, y, CELL_W, CELL_H, color=255, fill=True)
                else:
                    cell_confidence[row][col] *= DECAY
        mask.binary([(127, 255)])
        mask.close(2)
        mask.open(2)

        tracker.predict()
        px, py = tracker.position() if tracker.tracking else (-1000, -1000)
        best = None
        best_score = 0
        for blob in mask.find_blobs([(127, 255)], pixels_threshold=50, area_threshold=50, merge=True):
            if 0.5 <= blob.w() / blob.h() <= 2.0 and blob.solidity() >= 0.4 and blob.elongation() <= 2.0:
                x, y, w, h = blob.rect()
                avg_conf = 0.0
                count = 0
                for r in range(y // CELL_H, min(N_ROWS, (y + h) // CELL_H + 1)):
                    for c in range(x // CELL_W, min(N_COLS, (x + w) // CELL_W + 1)):
                        avg_conf += cell_confidence[r][c]
                        count += 1
                if count > 0:
                    avg_conf /= count
                score = blob.area() * avg_conf
                dist = math.sqrt((blob.cx() - px) ** 2 + (blob.cy() - py) ** 2)
                if dist < 20:
                    score *= 1.8
                if score > best_score:
                    best = blob
                    best_score = score
        if best is not None:
            tracker.correct(best.cx(), best.cy())

        line = "F," + str(n) + ",,"
        if tracker.tracking:
            tx, ty = tracker.position()
            line += "1," + str(tx) + "," + str(ty) + "," + str(tracker.radius()) + ","
            row = max(0, min(N_ROWS - 1, ty // CELL_H))
            col = max(0, min(N_COLS - 1, tx // CELL_W))
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr, cc = row + dr, col + dc
                    if 0 <= rr < N_ROWS and 0 <= cc < N_COLS:
                        cell_confidence[rr][cc] = min(cell_confidence[rr][cc] + 1.0, 1.0)
        else:
            line += "0,,,,"
        if best is not None:
            line += "%d,%d,%d,%d," % best.rect() + str(best_score)
        else:
            line += ",,,,"
        print(line)
        img.draw_string(2, 2, "FPS %.1f" % clock.fps(), color=(255, 255, 255))
        n += 1


if __name__ == "__main__":
    FRAME_SIZE = sensor.HQVGA
    init_balloon_sensor(R_GAIN, G_GAIN, B_GAIN, framesize=FRAME_SIZE)
    sensor.skip_frames(time=1000)
    if sampling_position in ("left", "center", "right"):
        run_ab_sampling()
    else:
        run_detection()
'''

GREEN_P = ("[[0.06648995130456438, 0.03894668705062418], "
           "[0.03894668705062418, 0.04080686043173657]]")


def variant(*edits: tuple[str, str], text: str = SCRIPT) -> str:
    """SCRIPT with each (old, new) replaced; every old text must occur exactly once."""
    for old, new in edits:
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
        text = text.replace(old, new)
    return text


def line_of(snippet: str, text: str = SCRIPT) -> int:
    """The 1-based line of the only line of `text` holding `snippet`."""
    hits = [i for i, line in enumerate(text.splitlines(), 1) if snippet in line]
    assert len(hits) == 1, (snippet, hits)
    return hits[0]


def write(tmp_path, text: str, name: str = "detection.py"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def camera_lines(text: str, video, frames: int):
    """The script's per-frame lines on the emulated camera, and the video frame of each."""
    run = run_script(text, video, frames=frames, fps=FPS, filename="detection.py")
    assert run.stopped == "frames", run.traceback
    lines = [line for line in run.lines if line.text.startswith("F,")]
    # the set-up takes no snapshot (skip_frames only): every snapshot is one loop frame
    assert len(lines) == frames == run.snapshots
    assert [int(line.text.split(",")[1]) for line in lines] == list(range(frames))
    loop = [line.source_frame for line in lines]
    assert loop == list(range(loop[0], loop[0] + frames))  # consecutive video frames
    return [line.text for line in lines], loop


def assert_eval_equals_script(profile, text: str, video, frames: int) -> list[str]:
    lines, loop = camera_lines(text, video, frames)
    host = host_bodies(profile, video, loop)
    for n, (cam, ref) in enumerate(zip(lines, host)):
        assert cam == ref, f"frame {n} (video frame {loop[n]}): script {cam!r} != eval {ref!r}"
    return lines


def differing(profile, text: str, video, frames: int) -> int:
    lines, loop = camera_lines(text, video, frames)
    return sum(a != b for a, b in zip(lines, host_bodies(profile, video, loop)))


# ------------------------------------------------------------------------------ what is read

def test_the_seed_script_is_read_value_by_value(tmp_path):
    r = import_script(write(tmp_path, SCRIPT))
    at = line_of
    expect = {
        "colour.mean": ((-23.083288983501863, 15.278960439950328), at("GAUSSIAN_INFO = ")),
        "camera.framesize": ("HQVGA", at("sensor.set_framesize(framesize)")),
        "camera.fov_wide": (True, at("IOCTL_SET_FOV_WIDE")),
        "detector.grid_rows": (12, at("N_ROWS, N_COLS = 12, 18")),
        "detector.grid_cols": (18, at("N_ROWS, N_COLS = 12, 18")),
        "detector.sensitivity": (2.7, at("SENSITIVITY = 2.7")),
        "detector.decay": (0.7, at("DECAY = 0.7")),
        "detector.close": (2, at("mask.close(2)")),
        "detector.open": (2, at("mask.open(2)")),
        "detector.pixels_threshold": (50, at("find_blobs(")),
        "detector.area_threshold": (50, at("find_blobs(")),
        "detector.merge": (True, at("find_blobs(")),
        "detector.aspect_min": (0.5, at("blob.solidity() >= 0.4")),
        "detector.aspect_max": (2.0, at("blob.solidity() >= 0.4")),
        "detector.solidity_min": (0.4, at("blob.solidity() >= 0.4")),
        "detector.elongation_max": (2.0, at("blob.solidity() >= 0.4")),
        "detector.near_radius": (20.0, at("if dist < 20:")),
        "detector.near_boost": (1.8, at("score *= 1.8")),
        "detector.lock_boost": (True, at("cell_confidence[rr][cc] + 1.0")),
        "tracker.dt": (0.025, at("DT = 0.025")),
        "tracker.q": (3.0, at("Q = 3.0")),
        "tracker.r": (10.0, at("R = 10.0")),
        "tracker.vel_alpha": (0.6, at("VEL_ALPHA = 0.6")),
        "tracker.vel_decay": (0.98, at("VEL_DECAY = 0.98")),
        "tracker.pos_smooth_alpha": (0.8, at("POS_SMOOTH_ALPHA = 0.8")),
        "tracker.max_cov_trace": (400.0, at("MAX_COV_TRACE = 400")),
        "R_GAIN": (84, at("R_GAIN = 84")),
    }
    for key, (value, line) in expect.items():
        assert r.found[key] == (value, f"line {line}"), key
    # the threshold is given as T: threshold_factor = T * SENSITIVITY, and the found says so
    value, where = r.found["detector.threshold_factor"]
    assert value == 0.35 and where.startswith(f"line {at('CONFIDENCE_THRESHOLD = ')} (")
    assert "CONFIDENCE_THRESHOLD" in where and "SENSITIVITY" in where
    # margin: find_blobs without it uses OpenMV's default
    assert r.found["detector.margin"][0] == 0 and "default" in r.found["detector.margin"][1]
    assert r.missing == []
    # only the white-balance gains are not importable; they equal main.py's, so no note
    assert [u[:2] for u in r.unresolved] == [(g, line_of(f"{g} = ")) for g in
                                             ("R_GAIN", "G_GAIN", "B_GAIN")]
    assert all("not importable" in u[2] and "[camera.gains]" in u[2] for u in r.unresolved)
    assert r.notes == []
    p = r.profile
    assert p.profile.legacy and p.name == "detection" and p.camera.gains is None
    assert p.colour.given_precision is not None
    assert [list(row) for row in p.colour.precision] == json.loads(GREEN_P)
    assert params_from_profile(p)["threshold"] == 0.35 * (1.0 / 2.7)
    # the same text, passed as a string, gives the same profile
    assert import_script(SCRIPT, name="detection").profile == p


# ------------------------------------------------------------------------------ the proof

@pytest.mark.parametrize("clip", ["disc_mp4", "busy_pngs"])
def test_eval_equals_the_script_frame_for_frame(clip, request, tmp_path):
    video = request.getfixturevalue(clip)
    profile = import_script(write(tmp_path, SCRIPT)).profile
    lines = assert_eval_equals_script(profile, SCRIPT, video, 60)
    # the frames are not trivial: a lock, chosen blobs, and frames without any
    assert all(",1," in line for line in lines)
    assert any(line.endswith(",,,,") for line in lines) == (clip == "busy_pngs")
    assert sum(not line.endswith(",,,,") for line in lines) > 30


def test_the_written_profile_in_balloon_eval_equals_the_script(disc_mp4, tmp_path, cli):
    """Through the file `balloon profile import` writes, and `evaluate()`'s CSV rows."""
    script = write(tmp_path, SCRIPT)
    out = tmp_path / "imported.toml"
    assert cli("profile", "import", script, "-o", out).exit_code == 0
    lines, loop = camera_lines(SCRIPT, disc_mp4, 30)
    rows_csv = tmp_path / "eval.csv"
    report = evaluate(disc_mp4, out, start=loop[0], end=loop[-1] + 1, csv_path=rows_csv)
    with rows_csv.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert report.frames == len(rows) == len(lines) == 30
    for row, line in zip(rows, lines):
        f = line.split(",")
        assert row["tracking"] == f[3]
        # the camera's values at its resolution: the CSV's det_* columns (the clip is larger)
        assert (row["det_track_x"], row["det_track_y"], row["det_radius"]) == tuple(f[4:7])
        assert (row["det_blob_x"], row["det_blob_y"], row["det_blob_w"],
                row["det_blob_h"]) == tuple(f[7:11])
        assert row["score"] == (f"{float(f[11]):.3f}" if f[11] else "")


RETUNED = variant(
    ("SENSITIVITY = 2.7", "SENSITIVITY = 2.2"),
    (GREEN_P, "[[0.05, 0.03], [0.03, 0.035]]"),
    ("FRAME_SIZE = sensor.HQVGA", "FRAME_SIZE = sensor.QVGA"),
    ("mask.close(2)", "mask.close(1)"),
)


def test_a_retuned_script_is_matched_too(busy_pngs, tmp_path):
    r = import_script(write(tmp_path, RETUNED))
    p = r.profile
    assert p.detector.sensitivity == 2.2 and p.detector.close == 1
    assert p.colour.precision == ((0.05, 0.03), (0.03, 0.035))
    assert p.camera.framesize == "QVGA" and r.found["camera.framesize"][0] == "QVGA"
    assert r.missing == [] and r.notes == []
    assert_eval_equals_script(p, RETUNED, busy_pngs, 60)
    # and the comparison tells: the seed's sensitivity, HQVGA, or no legacy would not match
    for wrong in (dataclasses.replace(p, detector=dataclasses.replace(p.detector,
                                                                      sensitivity=2.7)),
                  dataclasses.replace(p, camera=dataclasses.replace(p.camera,
                                                                    framesize="HQVGA")),
                  dataclasses.replace(p, profile=dataclasses.replace(p.profile, legacy=False),
                                      detector=dataclasses.replace(p.detector,
                                                                   elongation_max=0.8))):
        assert differing(wrong, RETUNED, busy_pngs, 60) > 20


def test_a_constant_the_script_inlines_stays_default(busy_pngs, tmp_path):
    text = variant(("DECAY = 0.7  # how fast a cell's confidence fades\n", ""),
                   ("cell_confidence[row][col] *= DECAY", "cell_confidence[row][col] *= 0.7"),
                   ("VEL_DECAY = 0.98\n", ""),
                   ("self.X[2][0] *= VEL_DECAY", "self.X[2][0] *= 0.98"),
                   ("self.X[3][0] *= VEL_DECAY", "self.X[3][0] *= 0.98"))
    r = import_script(write(tmp_path, text))
    assert r.missing == ["detector.decay", "tracker.vel_decay"]
    assert "detector.decay" not in r.found and "tracker.vel_decay" not in r.found
    assert r.profile.detector.decay == 0.7 and r.profile.tracker.vel_decay == 0.98
    assert_eval_equals_script(r.profile, text, busy_pngs, 30)


def test_a_value_only_running_the_script_knows_is_never_guessed(tmp_path):
    text = variant(("SENSITIVITY = 2.7", "def read_config():\n    return 2.2\n\n\n"
                                         "SENSITIVITY = read_config()"))
    r = import_script(write(tmp_path, text))
    unresolved = {u[0]: u for u in r.unresolved}
    line = line_of("SENSITIVITY = read_config()", text)
    assert unresolved["SENSITIVITY"][:2] == ("SENSITIVITY", line)
    assert "read_config()" in unresolved["SENSITIVITY"][2]
    # the threshold depends on it: not known either, not derived from a guess
    assert unresolved["CONFIDENCE_THRESHOLD"][1] == line_of("CONFIDENCE_THRESHOLD = ", text)
    assert "depends on SENSITIVITY" in unresolved["CONFIDENCE_THRESHOLD"][2]
    for key in ("detector.sensitivity", "detector.threshold_factor"):
        assert key not in r.found and key not in r.missing
    assert (r.profile.detector.sensitivity, r.profile.detector.threshold_factor) == (2.7, 0.35)


def test_an_unknown_value_keeps_the_default_the_script_may_also_use(busy_pngs, tmp_path):
    text = variant(("DT = 0.025", "def frame_period():\n    return 0.025\n\n\n"
                                  "DT = frame_period()"))
    r = import_script(write(tmp_path, text))
    assert [u[0] for u in r.unresolved if u[0] == "DT"] == ["DT"]
    assert "tracker.dt" not in r.found and r.profile.tracker.dt == 0.025
    assert_eval_equals_script(r.profile, text, busy_pngs, 30)


def test_a_threshold_given_as_a_plain_literal(busy_pngs, tmp_path):
    text = variant(("CONFIDENCE_THRESHOLD = 0.35 * (1.0 / SENSITIVITY)",
                    "CONFIDENCE_THRESHOLD = 0.16"))
    r = import_script(write(tmp_path, text))
    factor, where = r.found["detector.threshold_factor"]
    assert where.startswith(f"line {line_of('CONFIDENCE_THRESHOLD = 0.16', text)} (")
    assert "0.16" in where and "SENSITIVITY 2.7" in where
    # the legacy threshold is threshold_factor * (1.0 / sensitivity): exactly the script's T
    assert factor * (1.0 / 2.7) == 0.16
    assert params_from_profile(r.profile)["threshold"] == 0.16
    assert_eval_equals_script(r.profile, text, busy_pngs, 30)


@pytest.mark.parametrize("expr, sensitivity", [
    ("0.35 / SENSITIVITY", 2.7), ("0.123456789", 2.7), ("1 / 7.5", 1.9),
    ("0.3 * (1.0 / SENSITIVITY)", 3.0), ("0.2", 1.5),
])
def test_any_threshold_expression_gives_the_scripts_threshold_exactly(tmp_path, expr,
                                                                      sensitivity):
    text = variant(("SENSITIVITY = 2.7", f"SENSITIVITY = {sensitivity}"),
                   ("CONFIDENCE_THRESHOLD = 0.35 * (1.0 / SENSITIVITY)",
                    f"CONFIDENCE_THRESHOLD = {expr}"))
    r = import_script(write(tmp_path, text))
    want = eval(expr, {"SENSITIVITY": sensitivity})  # the test's own check, not the importer
    assert params_from_profile(r.profile)["threshold"] == want
    assert r.profile.detector.sensitivity == sensitivity


def test_gains_other_than_main_pys_are_reported(busy_pngs, tmp_path):
    text = variant(("R_GAIN = 84", "R_GAIN = 120"))
    r = import_script(write(tmp_path, text))
    line = line_of("R_GAIN = 84")
    assert r.found["R_GAIN"] == (120, f"line {line}")
    assert ("R_GAIN", line) in [u[:2] for u in r.unresolved]
    assert len(r.notes) == 1 and "120/64/88" in r.notes[0] and "84/64/88" in r.notes[0]
    assert r.profile.camera.gains is None
    # why it matters: the emulated GC2145 applies 0xAD/0xAE/0xAF, eval's frames do not
    assert differing(r.profile, text, busy_pngs, 20) > 0


def test_a_fixed_confidence_quirk_is_pointed_out(tmp_path):
    twice = (" " * 20 + "cell_confidence[row][col] = min(cell_confidence[row][col] + conf, "
             "1.0)\n")
    text = SCRIPT.replace(twice + twice, twice)
    assert text != SCRIPT
    r = import_script(write(tmp_path, text))
    assert len(r.notes) == 1 and "added once" in r.notes[0] and "legacy" in r.notes[0]


# ------------------------------------------------------------------------------ errors

def test_a_file_that_is_not_python_is_a_clear_error(tmp_path):
    text = variant(("def run_detection():", "def run_detection(:"))
    with pytest.raises(ScriptImportError) as info:
        import_script(write(tmp_path, text))
    line = line_of("def run_detection(:", text)
    assert f"detection.py:{line}: not a Python script" in str(info.value)
    assert isinstance(info.value, ProfileError) and isinstance(info.value, BalloonError)
    notes = tmp_path / "notes.md"
    notes.write_text("# Tuning notes\nSensitivity 2.7 works in the arena.\n", encoding="utf-8")
    with pytest.raises(ScriptImportError, match=r"notes.md:2: not a Python script"):
        import_script(notes)
    # a profile TOML happens to parse as Python (lists, names, assignments): no colour model
    toml = tmp_path / "p.toml"
    toml.write_text(profiles.dumps(import_script(SCRIPT).profile), encoding="utf-8")
    with pytest.raises(ScriptImportError, match="no colour model"):
        import_script(toml)
    (tmp_path / "bin.py").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ScriptImportError, match="not UTF-8"):
        import_script(tmp_path / "bin.py")
    with pytest.raises(ScriptImportError, match="not found"):
        import_script(tmp_path / "absent.py")


def test_a_script_without_gaussian_info_is_a_clear_error(tmp_path):
    text = variant(("GAUSSIAN_INFO = ", "COLOUR_TEXT = "),
                   ("GAUSSIAN_INFO.split", "COLOUR_TEXT.split"))
    with pytest.raises(ScriptImportError, match="no colour model.*GAUSSIAN_INFO"):
        import_script(write(tmp_path, text))
    text = variant(('GAUSSIAN_INFO = "[', 'GAUSSIAN_INFO = open("gaussian.txt").read() #"['))
    with pytest.raises(ScriptImportError, match=r"detection.py:\d+: GAUSSIAN_INFO cannot be "
                                                r"read without running the script"):
        import_script(write(tmp_path, text))
    text = variant(('GAUSSIAN_INFO = "[', 'GAUSSIAN_INFO = "[1.0, ['))
    with pytest.raises(ScriptImportError, match="GAUSSIAN_INFO"):
        import_script(write(tmp_path, text))


# ------------------------------------------------------------------------------ small scripts

HEADER = 'GAUSSIAN_INFO = "[1.0, 2.0] , [[0.5, 0.0], [0.0, 0.5]]"\n'


def test_other_spellings_of_the_filters_are_read():
    r = import_script(HEADER + """\
MIN_SOLIDITY = 0.55
NEAR = 15


def run_detection():
    N_ROWS, N_COLS = [10, 16]
    for blob in mask.find_blobs([(200, 255)], pixels_threshold=20):
        aspect = blob.w() / blob.h()
        if aspect < 0.6 or aspect > 1.0 / 0.6:
            continue
        if blob.solidity() < MIN_SOLIDITY:
            continue
        score = blob.area()
        if d < NEAR:
            score = score * 2
""")
    f = {k: v[0] for k, v in r.found.items()}
    assert (f["detector.grid_rows"], f["detector.grid_cols"]) == (10, 16)
    assert (f["detector.aspect_min"], f["detector.aspect_max"]) == (0.6, 1.0 / 0.6)
    assert f["detector.solidity_min"] == 0.55
    assert (f["detector.near_radius"], f["detector.near_boost"]) == (15.0, 2.0)
    # find_blobs without area_threshold / merge uses OpenMV's defaults, and says so
    assert (f["detector.pixels_threshold"], f["detector.area_threshold"],
            f["detector.merge"]) == (20, 10, False)
    assert "default" in r.found["detector.area_threshold"][1]
    for key in ("detector.close", "detector.open", "detector.elongation_max",
                "detector.lock_boost", "tracker.dt", "camera.framesize"):
        assert key in r.missing
    assert r.notes == [] and r.unresolved == []


def test_the_evaluator_does_arithmetic_and_never_runs_code(tmp_path):
    marker = tmp_path / "ran"
    r = import_script(HEADER + f"""\
BASE = 0.5
DECAY = BASE ** 2 + 0.2
DT = 1 / 40
Q = -(-3)
R = (2 + 3) * 2
SENSITIVITY = __import__("os").system("touch {marker}")
MAX_COV_TRACE = open("{marker}", "w")
VEL_ALPHA = 10 ** 10 ** 10
""")
    assert not marker.exists()
    f = {k: v[0] for k, v in r.found.items()}
    assert (f["detector.decay"], f["tracker.dt"], f["tracker.q"], f["tracker.r"]) == (
        0.5 ** 2 + 0.2, 1 / 40, 3.0, 10.0)
    reasons = {name: reason for name, _line, reason in r.unresolved}
    assert set(reasons) == {"SENSITIVITY", "MAX_COV_TRACE", "VEL_ALPHA"}
    assert "a call" in reasons["SENSITIVITY"] and "too large" in reasons["VEL_ALPHA"]
    assert r.profile.detector.sensitivity == 2.7 and r.profile.tracker.vel_alpha == 0.6


def test_a_value_set_differently_under_a_condition_is_not_guessed():
    r = import_script(HEADER + "import sys\nSENSITIVITY = 2.7\nif sys.platform == 'x':\n"
                               "    SENSITIVITY = 2.0\n")
    assert [u[0] for u in r.unresolved] == ["SENSITIVITY"]
    assert "condition" in r.unresolved[0][2] and r.profile.detector.sensitivity == 2.7


def test_an_invalid_value_is_listed_and_stays_default():
    r = import_script(HEADER + "DECAY = 1.5\nN_ROWS = 2.5\n")
    reasons = {name: reason for name, _line, reason in r.unresolved}
    assert "must be a number in [0, 1]" in reasons["detector.decay"]
    assert "not an integer" in reasons["N_ROWS"]
    assert r.profile.detector.decay == 0.7 and r.profile.detector.grid_rows == 12


# ------------------------------------------------------------------------------ the command

def test_cli_writes_the_profile_and_refuses_to_overwrite_it(cli, tmp_path):
    script = write(tmp_path, SCRIPT)
    out = tmp_path / "team.toml"
    r = cli("profile", "import", script, "-o", out)
    assert r.exit_code == 0, r.stderr
    p = profiles.load(out)
    assert p == import_script(script, name="team").profile and p.profile.legacy
    assert "detector.sensitivity" in r.stdout and f"line {line_of('SENSITIVITY = 2.7')}" \
        in r.stdout
    assert f"unresolved (seed default kept): R_GAIN (line {line_of('R_GAIN = 84')})" \
        in r.stdout
    before = out.read_bytes()
    r = cli("profile", "import", write(tmp_path, RETUNED, "retuned.py"), "-o", out)
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.strip() == f"balloon: error: -o {out} exists (pass --force to replace it)"
    assert out.read_bytes() == before
    r = cli("profile", "import", tmp_path / "retuned.py", "-o", out, "--force", "--name", "x")
    assert r.exit_code == 0, r.stderr
    assert profiles.load(out).detector.sensitivity == 2.2 and profiles.load(out).name == "x"
    r = cli("profile", "import", script, "-o", script, "--force")
    assert r.exit_code == 1 and "is an input of this command" in r.stderr


def test_cli_json_and_the_default_output(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = variant(("DECAY = 0.7", "DECAY = decay_from_file()"))
    write(tmp_path, text)
    r = cli("profile", "import", "detection.py", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["profile"].endswith("profiles/detection.toml") and data["legacy"] is True
    assert (tmp_path / "profiles" / "detection.toml").is_file()
    assert data["found"]["detector.sensitivity"] == {
        "value": 2.7, "where": f"line {line_of('SENSITIVITY = 2.7', text)}"}
    assert data["found"]["colour.mean"]["value"] == [-23.083288983501863, 15.278960439950328]
    assert data["missing"] == [] and data["notes"] == []
    decay = [u for u in data["unresolved"] if u["name"] == "DECAY"]
    assert len(decay) == 1 and decay[0]["line"] == line_of("DECAY = decay_from_file()", text)
    assert "decay_from_file()" in decay[0]["reason"]
    assert "detector.decay" not in data["found"]


def test_cli_reports_a_syntax_error_on_one_line(cli, tmp_path):
    script = write(tmp_path, variant(("mask.open(2)", "mask.open(2")))
    r = cli("profile", "import", script, "-o", tmp_path / "x.toml")
    assert r.exit_code == 1 and not (tmp_path / "x.toml").exists()
    assert r.stderr.startswith(f"balloon: error: {script}:") and "not a Python script" in r.stderr
