"""Frame sources (videos, sequences, directories, globs) and the annotated writer."""

from __future__ import annotations

import weakref

import cv2
import numpy as np
import pytest

from balloon_cli.errors import VideoError
from balloon_cli.video import AnnotatedWriter, open_source

from .pipeline.synth import write_clip, write_images


def test_video_file_frames_and_selection(tmp_path):
    clip = write_clip(tmp_path / "c.mp4", 12)
    src = open_source(clip)
    assert src.kind == "video" and src.size_wh == (240, 160) and src.frame_count == 12
    frames = list(src)
    assert [i for i, _, _ in frames] == list(range(12))
    assert all(name is None and f.shape == (160, 240, 3) and f.dtype == np.uint8
               for _, name, f in frames)
    sel = open_source(clip, start=2, end=11, stride=4)
    assert [i for i, _, _ in sel] == [2, 6, 10] and sel.selected_count == 3
    assert [i for i, _, _ in open_source(clip, start=9)] == [9, 10, 11]


def test_printf_sequence_with_gaps(tmp_path):
    write_images(tmp_path, [1, 2, 5, 12])
    (tmp_path / "other.png").write_bytes(b"not matched")
    src = open_source(str(tmp_path / "image_%04d.png"))
    got = [(i, n) for i, n, _ in src]
    assert got == [(0, "image_0001.png"), (1, "image_0002.png"), (2, "image_0005.png"),
                   (3, "image_0012.png")]


def test_directory_and_glob_sort_naturally(tmp_path):
    write_images(tmp_path, [9, 10, 100, 2], pattern="f_%d.png")
    names = [n for _, n, _ in open_source(tmp_path)]
    assert names == ["f_2.png", "f_9.png", "f_10.png", "f_100.png"]
    names = [n for _, n, _ in open_source(str(tmp_path / "f_1*.png"), stride=2)]
    assert names == ["f_10.png"]
    one = list(open_source(tmp_path / "f_9.png"))
    assert len(one) == 1 and one[0][1] == "f_9.png"


def test_frames_are_read_lazily(tmp_path):
    paths = write_images(tmp_path, range(5))
    it = iter(open_source(tmp_path))
    next(it)
    paths[3].write_bytes(b"broken")            # not read yet: only fails when reached
    assert next(it)[0] == 1 and next(it)[0] == 2
    with pytest.raises(VideoError, match="cannot decode image .*image_0003.png"):
        next(it)


def _read_ahead_threads():
    import threading

    return [t for t in threading.enumerate() if t.name == "balloon-read-ahead"]


@pytest.mark.parametrize("kind", ["video", "images"])
def test_read_ahead_yields_what_iteration_yields_plus_prepare(tmp_path, kind):
    if kind == "video":
        path = write_clip(tmp_path / "c.mp4", 20)
    else:
        write_images(tmp_path, range(7))
        path = tmp_path
    src = open_source(path, start=1, stride=2)
    plain = list(src)
    ahead = list(src.read_ahead(depth=2, prepare=lambda f: int(f.sum())))
    assert [(i, n) for i, n, _, _ in ahead] == [(i, n) for i, n, _ in plain]
    for (_, _, f, extra), (_, _, g) in zip(ahead, plain):
        np.testing.assert_array_equal(f, g)
        assert extra == int(g.sum())
    assert [x[3] for x in src.read_ahead()] == [None] * len(plain)
    one = list(src.read_ahead(prepare=lambda f: int(f.sum()), prepare_thread=False))
    assert [(i, n, e) for i, n, _, e in one] == [(i, n, e) for i, n, _, e in ahead]
    for batch in (3, 4, 100):  # batches that do and do not divide the frame count
        for split in (True, False):
            got = list(src.read_ahead(depth=4, prepare=lambda f: int(f.sum()),
                                      prepare_thread=split, batch=batch))
            assert [(i, n, e) for i, n, _, e in got] == [(i, n, e) for i, n, _, e in ahead]
    assert not _read_ahead_threads()


def test_read_ahead_raises_at_the_failing_frame_and_stops(tmp_path):
    paths = write_images(tmp_path, range(6))
    paths[4].write_bytes(b"broken")
    got = []
    with pytest.raises(VideoError, match="cannot decode image .*image_0004.png"):
        for i, _, _, _ in open_source(tmp_path).read_ahead(depth=1):
            got.append(i)
    assert got == [0, 1, 2, 3]
    assert not _read_ahead_threads()
    got = []
    with pytest.raises(VideoError, match="cannot decode image .*image_0004.png"):
        for i, _, _, _ in open_source(tmp_path).read_ahead(batch=3):
            got.append(i)
    assert got == [0, 1, 2, 3]  # the frames before the failure, then the error
    assert not _read_ahead_threads()

    def boom(frame):
        raise ValueError("prepare failed")

    for split in (True, False):
        with pytest.raises(ValueError, match="prepare failed"):
            list(open_source(tmp_path, end=3).read_ahead(prepare=boom, prepare_thread=split))
        assert not _read_ahead_threads()


def test_leaving_a_read_ahead_loop_early_stops_its_thread(tmp_path):
    src = open_source(write_clip(tmp_path / "c.mp4", 40))
    it = src.read_ahead(depth=2)
    assert next(it)[0] == 0 and next(it)[0] == 1
    assert _read_ahead_threads()  # decoding ahead, blocked on the full queue
    it.close()
    assert not _read_ahead_threads()


@pytest.mark.parametrize("make, match", [
    (lambda d: d / "missing.mp4", r"missing.mp4: no such file or directory"),
    (lambda d: d, r"holds no images"),
    (lambda d: d / "x_%03d.jpg", r"no images match the sequence"),
    (lambda d: d / "*.jpg", r"no images match"),
])
def test_missing_or_empty_sources(tmp_path, make, match):
    with pytest.raises(VideoError, match=match):
        open_source(make(tmp_path))


def test_unreadable_and_empty_video(tmp_path):
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(VideoError, match=r"video .*empty.mp4 is empty \(0 bytes\)"):
        open_source(empty)
    junk = tmp_path / "junk.avi"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    with pytest.raises(VideoError, match=r"junk.avi"):
        open_source(junk)


def test_bad_selection(tmp_path):
    clip = write_clip(tmp_path / "c.mp4", 3)
    with pytest.raises(VideoError, match=r"--start 5 is past the end"):
        open_source(clip, start=5)
    with pytest.raises(VideoError, match=r"--stride must be >= 1, got 0"):
        open_source(clip, stride=0)
    with pytest.raises(VideoError, match=r"--end \(2\) must be greater than --start \(2\)"):
        open_source(clip, start=2, end=2)
    write_images(tmp_path / "s", range(2))
    with pytest.raises(VideoError, match=r"--start 2 is past the last frame \(2 images"):
        open_source(tmp_path / "s", start=2)


def test_annotated_writer_writes_on_success_only(tmp_path):
    out = tmp_path / "a.mp4"
    with AnnotatedWriter(out, (240, 160), 5.0) as w:
        for _ in range(4):
            w.write(np.full((160, 240, 3), 90, np.uint8))
        w.write(np.full((320, 480, 3), 90, np.uint8))            # resized to fit
    cap = cv2.VideoCapture(str(out))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == 5
    bad = tmp_path / "b.mp4"
    with pytest.raises(RuntimeError):
        with AnnotatedWriter(bad, (240, 160)) as w:
            w.write(np.zeros((160, 240, 3), np.uint8))
            raise RuntimeError("boom")
    assert not bad.exists() and not list(tmp_path.glob(".*"))


def test_decoded_frames_are_reused_only_when_nobody_holds_them(tmp_path):
    """Iteration decodes into frames it handed out before once they are released; a frame
    still held (directly or through a view) is never overwritten."""
    clip = write_clip(tmp_path / "c.mp4", 24)
    fresh = [f.copy() for _, _, f in open_source(clip)]
    kept, views, seen, reused = [], [], {}, 0
    for i, _, frame in open_source(clip):
        earlier = seen.get(id(frame))
        reused += earlier is not None and earlier() is frame  # the same object, alive
        seen[id(frame)] = weakref.ref(frame)
        if i % 4 == 0:
            kept.append((i, frame))
        elif i % 4 == 1:
            views.append((i, frame[10:20, 5:]))  # a view holds its frame
    for i, f in kept:
        np.testing.assert_array_equal(f, fresh[i])
    for i, v in views:
        np.testing.assert_array_equal(v, fresh[i][10:20, 5:])
    from balloon_cli import video

    if video._POOLING:
        assert reused >= 6  # the frames nobody kept were decoded into again
    else:
        assert reused == 0


@pytest.mark.parametrize("start, stride", [(0, 1), (3, 2)])
def test_first_read_ahead_continues_open_sources_capture(tmp_path, start, stride):
    """The first single-threaded iteration continues from the capture open_source checked
    the file with; every later iteration opens its own. All give the same frames."""
    clip = write_clip(tmp_path / "c.mp4", 12)
    cap, want = cv2.VideoCapture(str(clip)), []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        want.append(f)
    src = open_source(clip, start=start, stride=stride)
    assert len(src._opened) == 1
    for _ in range(2):
        got = [(i, f.copy()) for i, _, f, _ in src.read_ahead()]
        assert not src._opened
        assert [i for i, _ in got] == list(range(start, 12, stride))
        for i, f in got:
            np.testing.assert_array_equal(f, want[i])
    other = open_source(clip, start=start, stride=stride)
    assert [i for i, _, _ in other] == list(range(start, 12, stride))  # plain iteration
    assert not other._opened  # released, not used: it decodes with FFmpeg's own threads
