"""`balloon flash` against the emulated camera: upload, skip, backup, swap, reset, proof that the
detector runs; faults on the link; --restore; the USB-drive path; the CLI's lines."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest

from balloon_cli import profile as profiles
from balloon_cli.device import DeviceError, open_transport
from balloon_cli.device.emulator import registry, shutdown_all
from balloon_cli.device.emulator.fs import DEFAULT_MAIN_PY
from balloon_cli.firmware.flash import BACKUP, MAIN, NEW, FlashError, deploy_repl, flash, restore
from balloon_cli.firmware.mainpy import render_main

from .clips import green

_uids = itertools.count(0x100)


def new_board(video=None, **options) -> tuple[str, str]:
    """A URL that powers on a fresh board (kept on after close) and its serial number."""
    uid = f"3E00310019513330323{next(_uids):05X}"
    query = "&".join([f"uid={uid}", "keep=1", "fps=10"] + [f"video={video}"] * bool(video) +
                     [f"{k}={v}" for k, v in options.items()])
    return f"emu://nicla?{query}", uid


def fs_of(uid: str):
    board = registry.find(uid)
    assert board is not None, "the emulated board is gone"
    return board.fs


@pytest.fixture(autouse=True)
def _no_port_from_env(monkeypatch):
    monkeypatch.delenv("BALLOON_PORT", raising=False)


def test_dry_run_and_output_file(tmp_path: Path):
    result = flash(green(), dry_run=True)
    assert result.method == "file" and result.target is None and not result.reset
    out = tmp_path / "sub" / "main.py"
    result = flash(green(), output=out)
    assert out.read_text(encoding="utf-8") == render_main(green())
    assert result.target == str(out) and result.size == out.stat().st_size
    assert not list(out.parent.glob(".*tmp"))  # written atomically, nothing left over


def test_flash_uploads_keeps_a_backup_and_proves_the_detector_runs(disc_mp4):
    url, uid = new_board(disc_mp4)
    steps, progress = [], []
    result = flash(green(), port=url, on_step=steps.append,
                   progress=lambda done, total: progress.append((done, total)))
    assert steps == ["render", "compare", "upload", "swap", "reset", "wait"]
    assert progress[0] == (0, result.size) and progress[-1] == (result.size, result.size)
    assert result.uploaded and result.reset and result.backup == BACKUP
    assert [f.n for f in result.frames] == [0, 1, 2] and all(f.tracking for f in result.frames)
    fs = fs_of(uid)
    assert fs.read_bytes(MAIN) == render_main(green()).encode()
    assert fs.read_bytes(BACKUP) == DEFAULT_MAIN_PY.encode()
    assert not fs.exists(NEW) and not fs.exists(NEW + ".part")
    assert registry.find(uid).boots == 2  # power-on + the hard reset


def test_same_main_py_is_not_uploaded_again_but_restarted(disc_mp4):
    url, uid = new_board(disc_mp4)
    flash(green(), port=url)
    steps = []
    again = flash(green(), port=f"emu://nicla?serial={uid}", on_step=steps.append)
    assert not again.uploaded and again.backup is None and again.reset
    assert steps == ["render", "compare", "reset", "wait"] and len(again.frames) == 3
    assert fs_of(uid).read_bytes(BACKUP) == DEFAULT_MAIN_PY.encode()  # backup kept as it was


def test_a_second_profile_replaces_main_py_and_backs_up_the_first(disc_mp4):
    url, uid = new_board(disc_mp4)
    flash(green(), port=url)
    flash(green(legacy=True), port=f"emu://nicla?serial={uid}")
    fs = fs_of(uid)
    assert fs.read_bytes(MAIN) == render_main(green(legacy=True)).encode()
    assert fs.read_bytes(BACKUP) == render_main(green()).encode()


def test_no_reset_leaves_the_camera_alone(disc_mp4):
    url, uid = new_board(disc_mp4)
    result = flash(green(), port=url, reset=False)
    assert result.uploaded and not result.reset and "next reset" in result.note
    assert registry.find(uid).boots == 1


def test_link_cut_during_the_upload_leaves_main_py_untouched():
    url, uid = new_board(disconnect_after=600)
    progress = []
    with pytest.raises(FlashError) as info:
        flash(green(), port=url, progress=lambda done, total: progress.append(done))
    assert 0 < progress[-1] < len(render_main(green()))  # it failed in the middle
    assert str(info.value).startswith("uploading main.py failed: lost the connection")
    assert "the camera's main.py was not changed" in str(info.value)
    assert fs_of(uid).read_bytes(MAIN) == DEFAULT_MAIN_PY.encode()
    assert not fs_of(uid).exists(BACKUP)


@pytest.fixture(scope="module")
def step_bytes(disc_mp4) -> dict[str, int]:
    """Bytes the host has read from the camera when each step of a clean deploy starts
    (``open``: the raw REPL handshake), counted from the link's first byte as
    ``disconnect_after`` counts them. Measured, so the cuts below follow main.py's size."""
    url, _ = new_board(disc_mp4)
    at: dict[str, int] = {}
    with open_transport(url, timeout=5.0, enter_raw=False) as transport:
        read, count = transport.port.read, [0]

        def counted(*args, **kwargs):
            data = read(*args, **kwargs)
            count[0] += len(data)
            return data

        transport.port.read = counted
        at["open"] = count[0]
        transport.enter_raw_repl()
        deploy_repl(transport, render_main(green()).encode(), wait_timeout=10.0,
                    on_step=lambda step: at.setdefault(step, count[0]))
    shutdown_all()
    assert list(at) == ["open", "compare", "upload", "swap", "reset", "wait"]
    assert at["open"] < at["compare"] < at["upload"] < at["swap"] < at["reset"] < at["wait"]
    return at


OLD, NEW_FILE = "old", "new"


@pytest.mark.parametrize("where, cut, message, held", [
    # the raw REPL handshake: deploy_repl never starts
    ("open", lambda b: b["compare"] // 2, None, OLD),
    ("compare", lambda b: (b["compare"] + b["upload"]) // 2,
     "could not read the camera's main.py: lost the connection", OLD),
    ("upload", lambda b: (b["upload"] + b["swap"]) // 2,
     "uploading main.py failed: lost the connection", OLD),
    # the swap's reply is R\x01 + window (4 bytes), \x01 per window, \x04 (code received), then
    # its output "1\r\n" (printed after the move), \x04\x04>. A cut 2 bytes in stops the code
    # being sent; 4 bytes before the end, the move was done and only its answer is lost.
    # (The counts can differ by a byte between runs, in the raw REPL handshake.)
    ("swap, before the move", lambda b: b["swap"] + 2,
     f"moving {NEW} into place as {MAIN} failed: lost the connection", OLD),
    ("swap, after the move", lambda b: b["reset"] - 4,
     f"moving {NEW} into place as {MAIN} failed: lost the connection", NEW_FILE),
    # cut inside machine.reset()'s raw-paste handshake: the camera never restarts, no frames
    ("reset", lambda b: b["reset"] + 2, "main.py is in place, but ", NEW_FILE),
], ids=["open", "compare", "upload", "swap-before-move", "swap-after-move", "reset"])
def test_a_link_cut_in_each_step_fails_that_step_and_keeps_main_py_whole(
        where, cut, message, held, step_bytes, disc_mp4):
    """The link cut inside each step in turn: the error names that step, and main.py is
    the old or the new file (never a mix); an error before the swap says nothing changed."""
    url, uid = new_board(disc_mp4, disconnect_after=cut(step_bytes))
    new = render_main(green()).encode()
    progress: list[int] = []
    with pytest.raises(DeviceError) as info:
        with open_transport(url, timeout=5.0) as transport:  # the cut fails at once
            deploy_repl(transport, new, wait_timeout=3.0,  # expires only in the reset case
                        progress=lambda done, total: progress.append(done))
    text = str(info.value)
    if message is None:
        assert not isinstance(info.value, FlashError) and progress == [], text
    else:
        assert isinstance(info.value, FlashError) and text.startswith(message), text
    if where in ("compare", "upload"):
        assert "was not changed" in text or "nothing was changed" in text, text
    if where == "upload":
        assert 0 < progress[-1] < len(new), progress  # it failed in the middle of the file
    assert fs_of(uid).read_bytes(MAIN) == {OLD: DEFAULT_MAIN_PY.encode(), NEW_FILE: new}[held]


def test_a_main_py_that_crashes_later_is_reported_with_the_restore_step():
    url, uid = new_board(realtime=1)  # time.sleep_ms also sleeps on the host's clock
    script = (b"import time\nfor i in range(3):\n    time.sleep_ms(200)\n    print('F', i)\n"
              b"x = 1 / 0\n")
    with open_transport(url) as transport:
        with pytest.raises(FlashError) as info:
            deploy_repl(transport, script, wait_timeout=5.0)
    assert str(info.value) == (
        "main.py is in place, but it stopped on the camera: ZeroDivisionError: divide by zero "
        "(the previous main.py is kept as /flash/main.py.bak: restore it with "
        "`balloon flash --restore`)")


def test_a_main_py_that_crashes_at_once_is_found_at_the_repl_prompt():
    url, uid = new_board()
    with open_transport(url) as transport:
        with pytest.raises(FlashError, match="main.py is in place, but it is not running: the "
                                             "camera is at its REPL prompt"):
            deploy_repl(transport, b"x = 1 / 0\n", wait_timeout=0.5)


def test_a_main_py_that_prints_no_frames_times_out():
    url, uid = new_board()
    with open_transport(url) as transport:
        with pytest.raises(FlashError, match=r"no per-frame line arrived within 0.5 s after "
                                             r"the reset \(0 of 3\)"):
            deploy_repl(transport, b"import time\nwhile True:\n    time.sleep_ms(50)\n",
                        wait_timeout=0.5)


def test_restore_swaps_the_backup_back_and_forth(disc_mp4):
    url, uid = new_board(disc_mp4)
    flash(green(), port=url)
    port = f"emu://nicla?serial={uid}"
    result = restore(port)
    fs = fs_of(uid)
    assert fs.read_bytes(MAIN) == DEFAULT_MAIN_PY.encode() and result.reset
    assert fs.read_bytes(BACKUP) == render_main(green()).encode()
    restore(port, reset=False)
    assert fs.read_bytes(MAIN) == render_main(green()).encode()


def test_restore_without_a_backup_changes_nothing():
    url, uid = new_board()
    with pytest.raises(FlashError, match="there is no /flash/main.py.bak on the camera"):
        restore(url)
    assert fs_of(uid).read_bytes(MAIN) == DEFAULT_MAIN_PY.encode()


def test_drive_needs_the_openmv_marker(tmp_path: Path):
    with pytest.raises(FlashError, match=f"{tmp_path} is not an OpenMV camera's drive: it has "
                                         f"no .openmv_disk in its root"):
        flash(green(), drive=tmp_path)
    assert not (tmp_path / "main.py").exists()


def test_drive_copy_then_reset_over_serial_runs_the_new_main_py(tmp_path: Path, disc_mp4):
    drive = tmp_path / "NICLA"
    url, uid = new_board(disc_mp4, flash=drive)  # the camera's /flash is this directory
    open_transport(url, enter_raw=False).close()  # power on: the camera fills its new drive
    assert (drive / ".openmv_disk").exists()
    result = flash(green(), drive=drive, port=f"emu://nicla?serial={uid}")
    assert result.method == "drive" and result.uploaded and result.reset
    assert (drive / "main.py").read_bytes() == render_main(green()).encode()
    assert (drive / "main.py.bak").read_bytes() == DEFAULT_MAIN_PY.encode()
    assert len(result.frames) == 3  # the camera booted the file written to its drive


def test_drive_without_a_camera_port_asks_for_a_manual_reset(tmp_path: Path, monkeypatch):
    from balloon_cli.device import ports

    monkeypatch.setattr(ports, "_default_list_ports", lambda: [])
    (tmp_path / ".openmv_disk").write_bytes(b"")
    result = flash(green(), drive=tmp_path)
    assert not result.reset and "press the camera's reset button" in result.note
    assert (tmp_path / "main.py").exists() and not (tmp_path / "main.py.bak").exists()


# -- the CLI -------------------------------------------------------------------------------
def test_cli_flash_over_the_emulator(cli, disc_mp4):
    url, uid = new_board(disc_mp4)
    # the seed's fit: its model holds the synthetic disc (the recommended green.toml is
    # fitted to real frames)
    r = cli("flash", "--profile", "green-samples", "--port", url)
    assert r.exit_code == 0, r.stderr
    lines = r.stdout.splitlines()
    size = len(render_main(profiles.load_named("green-samples")).encode())
    assert lines[0].startswith(f"main.py → /flash/main.py ({size} bytes, sha256 ")
    assert lines[0].endswith("; previous kept as /flash/main.py.bak)")
    assert lines[1].startswith("detector running: 3 frames received, tracking at (")
    r = cli("flash", "--profile", "green-samples", "--port", f"emu://nicla?serial={uid}",
            "--json")
    data = json.loads(r.stdout)
    assert data["uploaded"] is False and data["reset"] is True and len(data["frames"]) == 3


def test_cli_flash_dry_run_and_usage_errors(cli, tmp_path: Path):
    out = tmp_path / "main.py"
    r = cli("flash", "--profile", "green", "-o", str(out))
    assert r.exit_code == 0 and out.exists() and r.stdout.startswith(f"main.py: written to {out}")
    r = cli("flash")
    assert (r.exit_code, r.stderr.strip()) == (2, "balloon: error: --profile is required (or "
                                                   "pass --restore)")
    r = cli("flash", "--restore", "--profile", "green")
    assert (r.exit_code, r.stderr.strip()) == (2, "balloon: error: --restore takes only --port, "
                                                   "--no-reset and --json")
    r = cli("flash", "--profile", "green", "--drive", str(tmp_path))
    assert r.exit_code == 1
    assert r.stderr.strip() == (
        f"balloon: error: {tmp_path} is not an OpenMV camera's drive: it has no .openmv_disk in "
        f"its root (pass the mount point of the camera's USB drive (the one holding "
        f".openmv_disk; on Linux often /media/$USER/<UUID>))")



def test_a_link_dropped_anywhere_in_the_upload_ends_in_one_line_exit_1(cli, tmp_path):
    """Issue 14 item 4: the link cut at byte N of the session, for N across the whole
    upload (the set-up, the raw-paste windows, the verify, the swap): `balloon flash`
    always ends with exit 1 and one error line, never a traceback; main.py is the old
    file or the new one."""
    profile = tmp_path / "g.toml"
    profiles.dump(profiles.load_named("green-samples"), profile)
    size = len(render_main(profiles.load(profile)).encode())
    cuts = sorted({*range(40, 2400, 181), *range(size // 2, size + 3000, size // 7)})
    for n in cuts:
        url, uid = new_board(disconnect_after=n)
        r = cli("flash", "--profile", profile, "--port", url)
        lines = [x for x in r.stderr.strip().splitlines() if x.strip()]
        assert r.exception is None, (n, repr(r.exception))
        assert r.exit_code in (0, 1), (n, r.exit_code, r.stderr)
        if r.exit_code == 1:
            assert len(lines) == 1 and lines[0].startswith("balloon: error: "), (n, lines)
        board = registry.find(uid)
        if board is not None:
            held = board.fs.read_bytes(MAIN)
            assert held in (DEFAULT_MAIN_PY.encode(), render_main(profiles.load(profile))
                            .encode()), n
