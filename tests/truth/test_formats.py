"""Ground-truth readers: MOTChallenge, plain CSV, CVAT XML; detection; one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli.synth import get_scene, write_clip
from balloon_cli.truth.formats import TruthError, detect_format, load


def _write(tmp_path, name, text, mode="w"):
    p = tmp_path / name
    if mode == "w":
        p.write_text(text, encoding="utf-8")
    else:
        p.write_bytes(text)
    return p


def _error(path, **kw) -> str:
    with pytest.raises(TruthError) as info:
        load(path, **kw)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


# -- MOTChallenge ------------------------------------------------------------------------------

MOT = """\
1,1,10,20,30,40,1,1,1.0
2,1,11,21,30,40,1,1,0.5
2,2,100,100,10,10,1,1,1
4,1,13,23,30,40,1,1,0.0
5,1,14,24,30,40,0,1,1
6,2,100,100,10,10,1,1,1
"""


def test_mot_frames_are_1_based_and_missing_rows_are_hidden(tmp_path):
    t = load(_write(tmp_path, "gt.txt", MOT), truth_id=1)
    assert t.format == "mot" and t.target == "id 1"
    # frames 1..6 -> 0..5; frame 5 (0-based 4) is a conf-0 "ignore" row: not scored
    assert t.frame.tolist() == [0, 1, 2, 3, 5]
    assert t.visible.tolist() == [True, True, False, False, False]  # 3: no row, 4: vis 0
    assert t.box_xywh_px[0].tolist() == [10, 20, 30, 40]
    assert np.isnan(t.box_xywh_px[2]).all()


def test_mot_only_id_is_the_target(tmp_path):
    p = _write(tmp_path, "gt.txt", "1,7,1,2,3,4\n3,7,1,2,3,4,1,1,-1\n")
    t = load(p)
    assert t.target is None and t.frame.tolist() == [0, 1, 2]
    assert t.visible.tolist() == [True, False, True]  # visibility -1 = unknown = visible


def test_mot_needs_an_id_when_several(tmp_path):
    p = _write(tmp_path, "gt.txt", MOT)
    assert _error(p) == f"{p}: holds 2 ids (1, 2) (choose the target with --truth-id N)"
    assert _error(p, truth_id=9) == f"{p}: no rows with id 9 (ids: 1, 2)"


@pytest.mark.parametrize("row, problem", [
    ("1,1,10,20,30", ("expected at least 6 comma-separated values "
                     "frame,id,x,y,w,h[,conf,class,visibility], got 5 "
                     "(a plain CSV needs a header line frame,x,y,w,h)")),
    ("0,1,10,20,30,40", "frame = 0 is invalid: MOTChallenge frames start at 1"),
    ("1.5,1,10,20,30,40", "frame = 1.5 is invalid: must be an integer"),
    ("2,1,10,20,-4,40", "w = -4 is invalid: must be a number >= 0"),
    ("2,1,x,20,4,40", "x = 'x' is invalid: must be a number"),
    ("2,1,1,2,3,inf", "h = inf is invalid: must be a finite number"),
    ("2,1,1,2,3,4,1,1,1.5", ("visibility = 1.5 is invalid: must be in [0, 1] (or -1 for "
                            "unknown)")),
    ("1,1,1,2,3,4", "id 1 already has a box in frame 1 (line 1)"),
])
def test_mot_bad_rows_name_file_line_and_problem(tmp_path, row, problem):
    p = _write(tmp_path, "gt.txt", f"1,1,10,20,30,40\n\n{row}\n")
    assert _error(p) == f"{p}: line 3: {problem}"


# -- plain CSV ---------------------------------------------------------------------------------

def test_synth_truth_csv(tmp_path):
    report = write_clip(f"{tmp_path}/clip/", tmp_path / "clip.csv",
                        get_scene("occlusion"), 30)
    t = load(report.truth)
    assert t.format == "csv" and len(t) == 30 and t.frame.tolist() == list(range(30))
    rows = (tmp_path / "clip.csv").read_text().splitlines()[1:]
    first = rows[0].split(",")
    assert t.box_xywh_px[0].tolist() == [float(v) for v in first[1:5]]
    assert int(t.visible.sum()) == report.visible_frames


def test_csv_optional_visible_extra_columns_and_empty_cells(tmp_path):
    p = _write(tmp_path, "t.csv", "Frame, X, y, w, h, note\n0,1,2,3,4,a\n2,,,,,hidden\n"
                                  "3,5,5,0,0,zero\n")
    t = load(p)
    assert t.frame.tolist() == [0, 2, 3] and t.visible.tolist() == [True, False, False]
    p = _write(tmp_path, "v.csv", "frame,x,y,w,h,visible\n0,1,2,3,4,1\n1,0,0,0,0,0\n"
                                  "2,1,2,3,4,false\n")
    assert load(p).visible.tolist() == [True, False, False]


@pytest.mark.parametrize("text, problem", [
    ("file,x,y,w,h\n", ("line 1: the header has no frame column (a plain CSV needs the "
                       "columns frame,x,y,w,h[,visible])")),
    ("frame,x,y\n", ("line 1: the header has no w, h columns (a plain CSV needs the columns "
                    "frame,x,y,w,h[,visible])")),
    ("frame,x,y,w,h\n0,1,2,3,4\n-1,1,2,3,4\n", ("line 3: frame = -1 is invalid: must be an "
                                               "integer >= 0")),
    ("frame,x,y,w,h\n0,1,2,3,4\n0,1,2,3,4\n", "line 3: frame 0 is listed twice (line 2)"),
    ("frame,x,y,w,h\n0,1,2,3\n", "line 2: expected 5 values, got 4"),
    ("frame,x,y,w,h,visible\n0,1,2,3,4,maybe\n", ("line 2: visible = 'maybe' is invalid: "
                                                 "must be 0 or 1")),
    ("frame,x,y,w,h,visible\n0,1,2,0,4,1\n", ("line 2: visible = 1 but the box is 0x4 "
                                             "pixels (a visible target needs w > 0 and h > 0)")),
    ("frame,x,y,w,h\n", "no rows after the header"),
])
def test_csv_errors(tmp_path, text, problem):
    p = _write(tmp_path, "t.csv", text)
    assert _error(p) == f"{p}: {problem}"


def test_csv_rejects_truth_id_and_label(tmp_path):
    p = _write(tmp_path, "t.csv", "frame,x,y,w,h\n0,1,2,3,4\n")
    assert _error(p, truth_id=1) == (f"{p}: --truth-id applies to MOTChallenge files and "
                                     f"CVAT tracks, not to a plain CSV")
    assert _error(p, truth_label="b") == (f"{p}: --truth-label applies to CVAT XML files, "
                                          f"not to a plain CSV")


# -- CVAT --------------------------------------------------------------------------------------

CVAT = """<?xml version="1.0" encoding="utf-8"?>
<annotations>
  <version>1.1</version>
  <meta><task><name>t</name></task></meta>
  <image id="0" name="frame_0000.png" width="320" height="240">
    <box label="balloon" occluded="0" source="manual" xtl="10.5" ytl="20" xbr="40.5" ybr="60"
         z_order="0"></box>
    <box label="hand" occluded="0" xtl="1" ytl="2" xbr="3" ybr="4"></box>
  </image>
  <image id="1" name="frame_0001.png" width="320" height="240">
    <box label="balloon" occluded="1" xtl="12" ytl="22" xbr="42" ybr="62"/>
  </image>
  <image id="3" name="frame_0003.png" width="320" height="240">
  </image>
</annotations>
"""


def test_cvat_images(tmp_path):
    p = _write(tmp_path, "annotations.xml", CVAT)
    t = load(p, truth_label="balloon")
    assert t.format == "cvat" and t.target == "label 'balloon'"
    assert t.frame.tolist() == [0, 1, 3] and t.visible.tolist() == [True, True, False]
    assert t.box_xywh_px[0].tolist() == [10.5, 20, 30, 40]
    assert t.image_size_wh == (320, 240)
    assert _error(p) == (f"{p}: holds 2 box labels ('balloon', 'hand') (choose the target "
                         f"with --truth-label NAME)")
    assert _error(p, truth_label="cat") == (f"{p}: no boxes labelled 'cat' "
                                            f"(labels: 'balloon', 'hand')")
    assert _error(p, truth_label="balloon", truth_id=3).startswith(
        f"{p}: --truth-id chooses a CVAT track")


def test_cvat_detected_by_content_without_xml_suffix(tmp_path):
    p = _write(tmp_path, "labels.txt", CVAT.replace('<box label="hand" occluded="0" '
                                                     'xtl="1" ytl="2" xbr="3" ybr="4"></box>',
                                                     ""))
    assert load(p).target is None


@pytest.mark.parametrize("change, problem", [
    (('xbr="40.5"', 'xbr="5"'), ("line 6: box corners are swapped (xtl=10.5, ytl=20, xbr=5, "
                                "ybr=60)")),
    (('ytl="22"', 'ytl="abc"'), "line 11: ytl = 'abc' is invalid: must be a number"),
    (('<image id="3"', '<image id="1"'), "line 13: image id 1 appears twice (line 10)"),
    (("</annotations>", ""), "line 16: not well-formed XML (no element found)"),
    (('<box label="hand"', '<box label="balloon"'),
     ("line 8: image id 0 has a second 'balloon' box (line 6) (one target per image: give "
     "the other object another label)")),
])
def test_cvat_errors(tmp_path, change, problem):
    p = _write(tmp_path, "a.xml", CVAT.replace(*change))
    assert _error(p, truth_label="balloon") == f"{p}: {problem}"


def test_cvat_rejects_other_roots_and_entities(tmp_path):
    p = _write(tmp_path, "a.xml", "<dataset><image id='0'/></dataset>")
    assert _error(p) == (f"{p}: line 1: the root element is <dataset>, not <annotations> "
                         f"(export the task as 'CVAT for images 1.1')")
    p = _write(tmp_path, "b.xml", '<?xml version="1.0"?>\n<!DOCTYPE a [<!ENTITY x "y">]>\n'
                                  "<annotations/>")
    assert "DTDs and entity declarations are not allowed" in _error(p)


CVAT_VIDEO = """<annotations><version>1.1</version>
<track id="0" label="balloon">
  <box frame="0" outside="0" occluded="0" keyframe="1" xtl="1" ytl="2" xbr="11" ybr="22"/>
  <box frame="1" outside="1" occluded="0" keyframe="1" xtl="1" ytl="2" xbr="11" ybr="22"/>
  <box frame="3" outside="0" occluded="1" keyframe="1" xtl="3" ytl="2" xbr="13" ybr="22"/>
</track>
<track id="4" label="balloon">
  <box frame="0" outside="0" occluded="0" keyframe="1" xtl="50" ytl="50" xbr="60" ybr="60"/>
</track>
</annotations>
"""


def test_cvat_video_tracks(tmp_path):
    p = _write(tmp_path, "video.xml", CVAT_VIDEO)
    t = load(p, truth_id=0)
    assert t.frame.tolist() == [0, 1, 2, 3] and t.visible.tolist() == [True, False, False, True]
    assert t.box_xywh_px[3].tolist() == [3, 2, 10, 20] and t.target == "track 0"
    assert _error(p) == (f"{p}: 2 tracks are labelled 'balloon' (track ids: 0, 4) "
                         f"(choose the target with --truth-id N)")


# -- files and detection -----------------------------------------------------------------------

def test_file_problems(tmp_path):
    assert _error(tmp_path / "nope.txt") == f"{tmp_path / 'nope.txt'}: no such file or directory"
    p = _write(tmp_path, "empty.csv", "\n \n")
    assert _error(p) == (f"{p}: empty file (expected MOTChallenge gt.txt, a CSV "
                         f"frame,x,y,w,h or CVAT XML)")
    p = _write(tmp_path, "bin.txt", b"1,1,1,1,1,1\n\xff\xfe\n", mode="wb")
    assert _error(p) == f"{p}: line 2: not UTF-8 text"


def test_detect_format():
    assert detect_format("a.XML", "") == "cvat"
    assert detect_format("gt.txt", "\n  1,2,3,4,5,6\n") == "mot"
    assert detect_format("gt.txt", "1,2,3.5e1,4,5,6") == "mot"
    assert detect_format("t.csv", "frame,x,y,w,h") == "csv"
    assert detect_format("t", "  <annotations>") == "cvat"


def test_lookup_aligns_and_marks_unlabelled(tmp_path):
    t = load(_write(tmp_path, "t.csv", "frame,x,y,w,h\n2,1,2,3,4\n5,,,,\n"))
    labelled, box, visible = t.lookup([0, 2, 5, 9])
    assert labelled.tolist() == [False, True, True, False]
    assert visible.tolist() == [False, True, False, False]
    assert box[1].tolist() == [1, 2, 3, 4] and math.isnan(box[0, 0])


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet="0123456789,.-\n <>=\"abcdefghilnorstvwxy/", max_size=200),
       st.sampled_from(["gt.txt", "t.csv", "a.xml"]))
def test_parsers_never_crash_on_junk(tmp_path_factory, text, name):
    p = tmp_path_factory.mktemp("junk") / name
    p.write_text(text, encoding="utf-8")
    try:
        t = load(p)
    except TruthError as exc:
        assert "\n" not in str(exc)
    else:
        assert len(t) > 0 and t.box_xywh_px.shape == (len(t), 4)
