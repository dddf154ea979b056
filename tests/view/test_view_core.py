"""The library behind `balloon view` and `balloon sample --cells`, without a browser: the
camera's grid lines, cells of a rectangle, the listen address, the HTTP endpoints, the CLI."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from balloon_cli.errors import SampleError
from balloon_cli.firmware.cells import Rect, cells_in_rect
from balloon_cli.firmware.view import (GridFrame, ViewHeader, format_grid_line,
                                       parse_grid_line)
from balloon_cli.view.server import ListenError, parse_listen

HEADER = ViewHeader(240, 160, (8, 7), 21, 28)


def _grid(n: int = 3) -> GridFrame:
    ab = tuple(tuple(((r - c) % 50 - 25, (r + c) % 40 - 20) for c in range(28))
               for r in range(21))
    return GridFrame(frame=n, t_ms=100 * n, ab=ab)


def test_grid_lines_round_trip_and_garbled_ones_are_dropped():
    g = _grid()
    line = format_grid_line(g)
    back = parse_grid_line(line)
    assert back is not None and back.ab == g.ab and (back.frame, back.t_ms) == (3, 300)
    assert parse_grid_line(line.replace(b",3,", b",4,", 1)) is None     # the CRC catches it
    assert parse_grid_line(line[:-40]) is None                          # torn
    assert parse_grid_line(b"G,1,2,3") is None


def test_cells_in_rect_takes_cells_three_quarters_inside():
    assert cells_in_rect(Rect(16, 14, 16, 7), HEADER) == ((2, 2), (2, 3))
    assert cells_in_rect(Rect(17, 14, 16, 7), HEADER) == ((2, 2), (2, 3))   # 7/8 inside
    assert cells_in_rect(Rect(19, 14, 16, 7), HEADER) == ((2, 3),)          # 5/8: out
    assert cells_in_rect(Rect(1, 1, 3, 3), HEADER) == ()
    assert len(cells_in_rect(Rect(0, 0, 240, 160), HEADER)) == 21 * 28


def test_rect_parse_errors_say_the_format():
    assert Rect.parse("96, 56,40,28") == Rect(96, 56, 40, 28)
    with pytest.raises(SampleError, match="is not X,Y,W,H"):
        Rect.parse("1,2")
    with pytest.raises(SampleError, match="is empty"):
        Rect.parse("1,2,0,5")


def test_listen_is_loopback_unless_named_explicitly():
    assert parse_listen(None) == ("127.0.0.1", 0)
    assert parse_listen("8000") == ("127.0.0.1", 8000)
    assert parse_listen("localhost:81") == ("localhost", 81)
    assert parse_listen("[::1]:9") == ("::1", 9)
    with pytest.raises(ListenError, match="not a loopback address"):
        parse_listen("0.0.0.0:8000")
    assert parse_listen("0.0.0.0:8000", allow_remote=True) == ("0.0.0.0", 8000)
    with pytest.raises(ListenError, match="port must be"):
        parse_listen("127.0.0.1:99999")


def _get(url: str):
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status, r.headers["Content-Type"], r.read()


def _post(url: str, body: dict):
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def test_endpoints_serve_frames_status_scatter_and_actions(running, tmp_path):
    running.wait_frames(3)
    url = running.server.url
    status, kind, page = _get(url)
    assert status == 200 and kind.startswith("text/html") and b"balloon view" in page
    status, kind, jpeg = _get(url + "frame.jpg?o=heat,track")
    assert kind == "image/jpeg" and jpeg[:2] == b"\xff\xd8"
    status, kind, png = _get(url + "scatter.png")
    assert kind == "image/png" and png[:4] == b"\x89PNG"
    data = json.loads(_get(url + "status.json")[2])
    assert data["width"] == 240 and data["model"] is True and data["block_ab"] is not None
    code, answer = _post(url + "sample", {"x": 96, "y": 56, "w": 40, "h": 28, "mode": "target"})
    assert code == 200 and answer["ok"] and answer["rows"] == 20
    code, answer = _post(url + "sample", {"x": 1, "y": 1, "w": 2, "h": 2})
    assert code == 400 and "holds no grid cell" in answer["error"]
    code, answer = _post(url + "sample", {"x": 96, "y": 56, "w": 40, "h": 28, "mode": "sky"})
    assert code == 400 and "mode 'sky' is invalid" in answer["error"]
    # nothing-lost: the rows sit in the .part until the session commits
    assert (tmp_path / "target.csv.part").exists() and not (tmp_path / "target.csv").exists()
    running.halt()
    assert (tmp_path / "target.csv").exists() and not (tmp_path / "target.csv.part").exists()


def test_sample_cells_cli_writes_the_cameras_cells(cli, tmp_path, view_clip, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("sample", "--cells", "96,56,40,28", "--port", f"emu://nicla?video={view_clip}",
            "--frames", "4", "--json")
    assert r.exit_code == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["rows"] == 80 and summary["frames"] == 4
    with open(tmp_path / "samples-cells.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    expected = set(cells_in_rect(Rect(96, 56, 40, 28), HEADER))
    assert {(int(x["row"]), int(x["col"])) for x in rows} == expected
    assert {int(x["frame"]) for x in rows} == {0, 1, 2, 3}
    assert all(int(x["a"]) < -10 for x in rows)     # the clip's green patch


def test_sample_needs_side_or_cells(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("sample", "--port", "emu://nicla")
    assert r.exit_code == 2 and "missing option '--side'" in r.stderr
    r = cli("sample", "--side", "left", "--cells", "1,1,40,40", "--port", "emu://nicla")
    assert r.exit_code == 1 and "--cells replaces --side" in r.stderr


def test_view_cli_prints_the_url_warns_off_loopback_and_exits_0_on_ctrl_c(tmp_path, view_clip):
    env = {**os.environ, "NO_COLOR": "1", "COLUMNS": "120"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "balloon_cli", "view", "--no-browser", "--listen", "0.0.0.0:0",
         "--port", f"emu://nicla?video={view_clip}"], cwd=tmp_path, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:"), url
        data = json.loads(_get(url + "status.json")[2])
        assert data["side"] == "center"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "serving on 0.0.0.0" in err and "view stopped" in err
