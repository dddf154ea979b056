"""`balloon eval`'s pictures: --out at the input's resolution (and the codec it says),
--frames-out PNGs with the overlays where the detector says, --plot without truth, and the
CSV/JSON in input pixels (det_* columns: the detector's own)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from balloon_cli import profile as profiles
from balloon_cli.scoring import overlay
from balloon_cli.scoring.eval import (CSV_COLUMNS, DETECTOR_COLUMNS, FRAME_PNG,
                                      PLOT_FILES_NO_TRUTH, evaluate)
from balloon_cli.video import FOURCCS, AnnotatedWriter, choose_codec

from ..pipeline.synth import (RADIUS, disc_centre, disc_profile, read_video, write_clip,
                              write_images)

N = 8
BIG = (320, 240)   # the input; the disc profile is HQVGA, 240x160
SX, SY = 320 / 240, 240 / 160
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "profiles").mkdir()
    profiles.dump(disc_profile(), tmp_path / "profiles" / "disc.toml")


@pytest.fixture
def big(tmp_path):
    return write_clip(tmp_path / "big.mp4", N, size_wh=BIG)


@pytest.fixture
def truth(tmp_path):
    r = RADIUS * BIG[0] // 240
    lines = ["frame,x,y,w,h,visible"]
    for i in range(N):
        cx, cy = disc_centre(i, BIG)
        lines.append(f"{i},{cx - r},{cy - r},{2 * r + 1},{2 * r + 1},{int(i != 5)}")
    path = tmp_path / "truth.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _json(r):
    assert r.exit_code == 0, r.stderr
    return json.loads(r.stdout)


# ------------------------------------------------------------------ coordinates


def test_scale_maps_pixel_centres_boxes_and_the_radius():
    s = overlay.Scale.between((240, 160), BIG)
    assert s.point(0, 0) == pytest.approx((0.5 * SX - 0.5, 0.5 * SY - 0.5))
    assert s.point(239.5, 159.5) == pytest.approx((319.5, 239.5))   # the far edge stays
    assert s.box(30, 20, 60, 40) == pytest.approx((40, 30, 80, 60))
    # sqrt(P00 + P11) with P00 == P11 = r^2 / 2, each axis scaled by its own factor
    r = 6.0
    assert s.radius(r) == pytest.approx(np.sqrt(r * r / 2 * SX ** 2 + r * r / 2 * SY ** 2))
    assert overlay.Scale.between((240, 160), (240, 160)).identity


def test_csv_and_json_are_in_input_pixels_with_the_detector_values_beside(cli, big, tmp_path):
    data = _json(cli("eval", big, "--profile", "disc", "--json", "--csv", "rows.csv"))
    assert data["coordinates"] == "input" and data["resized"] is True
    assert data["input_size"] == [320, 240] and data["resolution"] == [240, 160]
    det = data["detector"]
    assert det["resolution"] == [240, 160] and det["switch_distance"] == 40.0
    assert "switch_distance" not in data  # it is the detector's: only under "detector"
    # the jitter in input pixels is the detector's scaled by 1.33..1.5
    assert SX * 0.99 < data["jitter_median"] / det["jitter_median"] < SY * 1.01
    rows = _rows(tmp_path / "rows.csv")
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == N
    for i, row in enumerate(rows):
        assert row["tracking"] == "1" and row["detected"] == "1"
        tx, ty, dx, dy = (float(row[k]) for k in ("track_x", "track_y",
                                                 "det_track_x", "det_track_y"))
        # both rounded to 3 decimals in the file
        assert (tx, ty) == pytest.approx(((dx + 0.5) * SX - 0.5, (dy + 0.5) * SY - 0.5),
                                         abs=3e-3)
        assert float(row["blob_x"]) == pytest.approx(int(row["det_blob_x"]) * SX, abs=1e-3)
        assert float(row["blob_h"]) == pytest.approx(int(row["det_blob_h"]) * SY, abs=1e-3)
        assert float(row["radius"]) == pytest.approx(
            float(row["det_radius"]) * np.sqrt((SX ** 2 + SY ** 2) / 2), abs=3e-3)
        if i >= 3:  # on the disc in the input's pixels (blobs are made of 13 px cells)
            cx, cy = disc_centre(i, BIG)
            assert abs(float(row["blob_cx"]) - cx) < 10 and abs(float(row["blob_cy"]) - cy) < 10
            assert abs(int(row["det_blob_cx"]) - ((cx + 0.5) / SX - 0.5)) < 8


def test_csv_of_an_input_at_the_profile_size_has_equal_columns(cli, tmp_path):
    clip = write_clip(tmp_path / "small.mp4", N)
    data = _json(cli("eval", clip, "--profile", "disc", "--json", "--csv", "rows.csv"))
    assert data["resized"] is False and data["coordinates"] == "input"
    for row in _rows(tmp_path / "rows.csv"):
        for det in DETECTOR_COLUMNS:
            assert row[det] == row[det[4:]]


# ------------------------------------------------------------------ --out


def test_out_is_at_the_input_size_and_says_its_codec(cli, big, truth, tmp_path):
    r = cli("eval", big, "--profile", "disc", "--truth", truth, "--out", "ann.mp4",
            "--csv", "rows.csv")
    assert r.exit_code == 0, r.stderr
    expected = choose_codec(tmp_path / "x.mp4", BIG)
    assert expected in FOURCCS
    name = "H.264" if expected in ("avc1", "H264") else "MPEG-4 Part 2"
    line = [x for x in r.stdout.splitlines() if x.startswith("annotated video codec:")]
    assert line == [f"annotated video codec: {name} ({expected}), 320x240"
                    + ("" if name == "H.264" else
                       "; no H.264 encoder in this OpenCV build (browsers may not play it)")]
    frames = read_video(tmp_path / "ann.mp4")
    assert len(frames) == N and frames[0].shape == (240, 320, 3)
    # the white cross where the detector's track lands in the input's pixels (not where it
    # is in the detector's), the status band at the top
    rows = _rows(tmp_path / "rows.csv")
    for frame, row in zip(frames[2:], rows[2:]):
        x, y = round(float(row["track_x"])), round(float(row["track_y"]))
        assert frame[y, x].min() > 200, (row["frame"], frame[y, x])
        dx, dy = int(float(row["det_track_x"])), int(float(row["det_track_y"]))
        assert abs(x - dx) > 10    # far enough apart to tell the two
        assert frame[3:10, 260:316].mean() < 60   # the dark band under the status line
    data = _json(cli("eval", big, "--profile", "disc", "--out", "ann.mp4", "--force",
                     "--json"))
    assert data["out"] == "ann.mp4" and data["out_codec"] == expected


def test_the_codec_probe_prints_nothing_on_stderr(tmp_path):
    """FFmpeg's own lines about a missing H.264 encoder go to file descriptor 2: the
    probe silences them (checked on the real stderr of a separate process)."""
    clip = write_clip(tmp_path / "c.mp4", 3, size_wh=BIG)
    done = subprocess.run([sys.executable, "-m", "balloon_cli", "eval", str(clip), "--profile",
                           "disc", "--out", str(tmp_path / "o.mp4"), "--json"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert json.loads(done.stdout)["out_codec"] in FOURCCS


def test_the_writer_falls_back_and_fails_in_one_line(tmp_path):
    with AnnotatedWriter(tmp_path / "a.mp4", BIG, fourccs=("XXXX", "mp4v")) as w:
        for _ in range(3):
            w.write(np.zeros((240, 320, 3), np.uint8))
    assert w.codec == "mp4v" and w.codec_name == "MPEG-4 Part 2"
    assert len(read_video(tmp_path / "a.mp4")) == 3
    from balloon_cli.errors import VideoError

    with pytest.raises(VideoError, match=r"cannot write video .*b.mp4: OpenCV has no encoder "
                                         r"for it \(tried XXXX\)"):
        with AnnotatedWriter(tmp_path / "b.mp4", BIG, fourccs=("XXXX",)):
            pass
    assert not list(tmp_path.glob(".*"))          # no probe or partial files left


def test_an_odd_sized_input_gets_an_even_video_with_the_same_coordinates(tmp_path):
    seq = tmp_path / "seq"
    write_images(seq, range(4), size_wh=(241, 161))
    report = evaluate(seq, disc_profile(), out_path=tmp_path / "o.mp4")
    frames = read_video(tmp_path / "o.mp4")
    assert report.input_size_wh == (241, 161) and len(frames) == 4
    assert frames[0].shape == (162, 242, 3)       # one black column and row added
    assert frames[0][:, 241].max() < 40 and frames[0][161, :].max() < 40


# ------------------------------------------------------------------ --frames-out


def test_frames_out_pngs_draw_where_the_detector_says(cli, big, truth, tmp_path):
    data = _json(cli("eval", big, "--profile", "disc", "--truth", truth, "--json",
                     "--csv", "rows.csv", "--frames-out", "frames"))
    assert data["frames_out"] == "frames" and data["frames_out_count"] == N
    names = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert names == [FRAME_PNG.format(i) for i in range(N)] == [
        f"frame_{i:05d}.png" for i in range(N)]
    prof = disc_profile()
    from balloon_cli.pipeline.params import params_from_profile

    params = params_from_profile(prof)
    lay = overlay.layout(params, BIG, (240, 160))
    assert lay.k >= 2 and lay.panel_wh == (320 * lay.k, 240 * lay.k)
    k = lay.k
    rows = _rows(tmp_path / "rows.csv")
    for i in (3, 5, 7):
        img = cv2.imread(str(tmp_path / "frames" / FRAME_PNG.format(i)))
        assert (img.shape[1], img.shape[0]) == lay.size_wh
        row = rows[i]
        ox, oy = lay.origins["frame"]
        # the track cross: input pixel (u, v) is at o + (u + 0.5) * k - 0.5 in the panel
        u, v = float(row["track_x"]), float(row["track_y"])
        px, py = round(ox + (u + 0.5) * k - 0.5), round(oy + (v + 0.5) * k - 0.5)
        assert tuple(img[py, px]) == overlay.CROSS_BGR, i
        # the chosen blob's box corners, red, from the detector's box scaled to the input
        x0 = round(int(row["det_blob_x"]) * SX * k)
        y0 = round(int(row["det_blob_y"]) * SY * k)
        x1 = round((int(row["det_blob_x"]) + int(row["det_blob_w"])) * SX * k) - 1
        y1 = round((int(row["det_blob_y"]) + int(row["det_blob_h"])) * SY * k) - 1
        for cx, cy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
            assert tuple(img[oy + cy, ox + cx]) == overlay.BLOB_BGR, (i, cx, cy)
        # the same box in the mask panel
        mx, my = lay.origins["mask"]
        assert tuple(img[my + y0, mx + x0]) == overlay.BLOB_BGR
        # the truth box, magenta, except where the truth says the disc is hidden (frame 5)
        r = RADIUS * BIG[0] // 240
        tx, ty = (c - r for c in disc_centre(i, BIG))
        corner = img[oy + round(ty * k), ox + round(tx * k)]
        if i == 5:
            assert tuple(corner) != overlay.TRUTH_BGR
        else:
            assert tuple(corner) == overlay.TRUTH_BGR
    # the mask panel: white in the cells filled this frame, black elsewhere
    img = cv2.imread(str(tmp_path / "frames" / FRAME_PNG.format(7)))
    mx, my = lay.origins["mask"]
    cw, ch = params["cell_w"] * SX * k, params["cell_h"] * SY * k
    u, v = float(rows[7]["det_track_x"]), float(rows[7]["det_track_y"])
    r, c = int(v) // params["cell_h"], int(u) // params["cell_w"]
    assert tuple(img[my + int((r + 0.5) * ch), mx + int((c + 0.5) * cw)]) == (255, 255, 255)
    assert tuple(img[my + 5, mx + 5]) == (0, 0, 0)


def test_frames_out_follows_the_output_rule(cli, big, tmp_path):
    (tmp_path / "frames").mkdir()
    assert cli("eval", big, "--profile", "disc", "--frames-out", "frames",
               "--end", "2").exit_code == 0          # an empty directory is fine
    r = cli("eval", big, "--profile", "disc", "--frames-out", "frames", "--end", "2")
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.splitlines() == [
        "balloon: error: --frames-out frames is not empty (pass --force to write into it "
        "(frame_NNNNN.png files of the same frames are replaced), or name a new directory)"]
    before = (tmp_path / "frames" / "frame_00000.png").stat().st_mtime_ns
    assert cli("eval", big, "--profile", "disc", "--frames-out", "frames", "--end", "2",
               "--force").exit_code == 0
    assert (tmp_path / "frames" / "frame_00000.png").stat().st_mtime_ns >= before
    (tmp_path / "file").write_text("x")
    r = cli("eval", big, "--profile", "disc", "--frames-out", "file")
    assert r.exit_code == 1 and "--frames-out file is a file, not a directory" in r.stderr
    r = cli("eval", big, "--profile", "disc", "--frames-out", "p", "--plot", "p")
    assert r.exit_code == 1 and "both name p" in r.stderr


def test_frames_out_never_writes_among_the_input_images(cli, tmp_path):
    write_images(tmp_path / "seq", range(3))
    for source in ("seq", "seq/image_%04d.png", "seq/*.png"):
        r = cli("eval", source, "--profile", "disc", "--frames-out", "seq", "--force")
        assert r.exit_code == 1 and "--frames-out seq is an input of this command" in r.stderr
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == [
        "image_0000.png", "image_0001.png", "image_0002.png"]


def test_frames_out_does_not_apply_to_stills(cli, tmp_path):
    write_images(tmp_path / "stills", range(2))
    boxes = tmp_path / "boxes.csv"
    boxes.write_text("file,label,x,y,w,h\nimage_0000.png,green,40,40,30,30\n")
    r = cli("eval", "stills", "--profile", "disc", "--truth", boxes, "--frames-out", "f")
    assert r.exit_code == 2
    assert "--frames-out does not apply to still frames" in r.stderr


# ------------------------------------------------------------------ --plot


def test_plot_without_truth(cli, big, tmp_path):
    data = _json(cli("eval", big, "--profile", "disc", "--json", "--plot", "plots"))
    assert data["plots"] == [f"plots/{n}" for n in PLOT_FILES_NO_TRUTH]
    for name in PLOT_FILES_NO_TRUTH:
        blob = (tmp_path / "plots" / name).read_bytes()
        assert blob[:8] == PNG
        img = cv2.imdecode(np.frombuffer(blob, np.uint8), cv2.IMREAD_COLOR)
        assert img.shape[0] > 300 and img.shape[1] > 500
    assert not (tmp_path / "plots" / "error.png").exists()
    r = cli("eval", big, "--profile", "disc", "--plot", "plots")
    assert r.exit_code == 1 and "trajectory.png exists (pass --force" in r.stderr
    assert cli("eval", big, "--profile", "disc", "--plot", "plots", "--force").exit_code == 0
    # an error.png of a scored run is not in the way of a run without truth (not written)
    (tmp_path / "p2").mkdir()
    (tmp_path / "p2" / "error.png").write_bytes(PNG)
    r = cli("eval", big, "--profile", "disc", "--plot", "p2")
    assert r.exit_code == 0, r.stderr
    assert "2 PNGs in p2" in r.stdout and (tmp_path / "p2" / "error.png").read_bytes() == PNG


def test_plot_with_truth_and_compare_names_the_profile(big, truth, tmp_path):
    report = evaluate(big, "disc", truth=truth, plot_dir=tmp_path / "p", compare_legacy=True)
    names = [p.rsplit("/", 1)[-1] for p in report.plot_paths]
    assert names == ["error.png", "trajectory.png", "precision.png", "success.png",
                     "timeline.png"]
    from balloon_cli.scoring.eval import run_label

    assert run_label(report) == "profile disc"
    assert run_label(report.compare) == "profile disc, legacy"


def test_the_trajectory_is_drawn_over_a_middle_frame(big, tmp_path):
    """The timeline keeps the middle frame of the selection at the input's size."""
    from balloon_cli.scoring import eval as ev

    seen = {}
    real = ev.write_plots

    def spy(directory, runs):
        seen.update(runs)
        return real(directory, runs)

    import unittest.mock as mock

    with mock.patch.object(ev, "write_plots", spy):
        evaluate(big, "disc", plot_dir=tmp_path / "p", start=1)
    report, line = seen["default"]
    assert list(line.frame) == list(range(1, N))
    assert line.background_frame == 1 + (N - 2) // 2
    assert line.background.shape == (240, 320, 3)
    assert np.isfinite(line.track_xy).all() and (line.peak_confidence <= 1).all()


def _capture_figures(monkeypatch, module, name):
    """The matplotlib figures `module.name` creates, kept to read their texts."""
    figures = []
    real = getattr(module, name)

    def keep(*args, **kwargs):
        fig = real(*args, **kwargs)
        figures.append(fig)
        return fig

    monkeypatch.setattr(module, name, keep)
    return figures


def _texts(fig):
    out = []
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        legend = ax.get_legend()
        if legend is not None:
            out += [t.get_text() for t in legend.get_texts()] + [legend.get_title().get_text()]
    for legend in fig.legends:
        out += [t.get_text() for t in legend.get_texts()]
    return out


def test_plots_say_what_they_show(monkeypatch, big, truth, tmp_path):
    from balloon_cli.scoring import plots

    figures = _capture_figures(monkeypatch, plots, "_figure")
    evaluate(big, "disc", truth=truth, plot_dir=tmp_path / "p", compare_legacy=True)
    error, trajectory, precision, success, timeline = (_texts(f) for f in figures)
    assert any("profile disc (mean" in t for t in error)
    assert any("profile disc, legacy (mean" in t for t in error)
    assert "x (input pixels, 0 to 320)" in trajectory
    assert "track, profile disc (colour: frame)" in trajectory
    assert "track, profile disc, legacy" in trajectory
    assert "truth box centre (truth.csv)" in trajectory
    assert any("background: frame 3" in t and "big.mp4" in t for t in trajectory)
    assert any("detector ran at 240x160" in t for t in trajectory)
    assert any(t.startswith("precision: share of visible frames") for t in precision)
    assert any(t.startswith("IoU threshold") for t in success)
    assert "track position\n(input px)" in timeline and "frame" in timeline
    assert "x, profile disc" in timeline and "y, truth (truth.csv)" in timeline
    assert figures[1].axes[0].images, "the trajectory has no frame under it"


def test_tune_plot_says_what_it_shows(monkeypatch):
    from balloon_cli.colour import plot
    from balloon_cli.scoring.tune import Score, Trial, search_png

    figures = _capture_figures(monkeypatch, plot, "new_figure")
    trials = [Trial(i, {}, Score(10, 5 + i % 2, 1), Score(10, 4, i % 3), "hits-2fl")
              for i in range(6)]
    png = search_png([("scene a held out", trials)], "hits-2fl", "leave one scene out",
                     "green")
    assert png[:8] == PNG
    texts = _texts(figures[-1])
    assert texts[0].startswith("balloon tune, base profile green: hits-2fl "
                               "(hits − 2 × false locks)")
    assert texts[1] == "on the tuning frames: hits − 2 × false locks (what the search maximises)"
    assert texts[2] == "on the held-out frames: hits − 2 × false locks"
    assert "scene a held out (6 trials)" in texts
    assert "base profile (trial 0, unchanged)" in texts


def test_plot_without_matplotlib_fails_before_any_frame(cli, big, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # import matplotlib -> ImportError
    r = cli("eval", big, "--profile", "disc", "--plot", "plots", "--csv", "rows.csv")
    assert r.exit_code == 1
    assert r.stderr.strip() == ("balloon: error: --plot needs matplotlib, which is not "
                                "installed (pip install 'balloon-cli[plot]')")
    assert not (tmp_path / "rows.csv").exists() and not (tmp_path / "plots").exists()
