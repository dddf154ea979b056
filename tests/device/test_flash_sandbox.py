"""The emulated /flash is a sandbox: every path goes through one checked mapping, nothing
outside /flash (and outside flash=DIR on the host) is reachable, and `/` holds only the
/flash mount, as on the board (creating there raises ENODEV)."""

from __future__ import annotations

import errno
import os

import pytest

from balloon_cli.device import RemoteError, open_transport
from balloon_cli.device.emulator.fs import FlashFS


@pytest.fixture
def mirrored(tmp_path):
    flash = tmp_path / "flash"
    fs = FlashFS(str(flash))
    fs.write_bytes("/flash/a.txt", b"mine")
    (tmp_path / "victim.toml").write_bytes(b"precious")
    return fs, flash, tmp_path


def _errno(call, *args):
    with pytest.raises(OSError) as info:
        call(*args)
    return info.value.errno


def test_escaping_paths_reach_nothing_outside(mirrored):
    fs, flash, outside = mirrored
    # the reported attack: a directory in / named so that slicing "/flash" off gives ".."
    assert _errno(fs.mkdir, "/abcde..") == errno.ENODEV
    assert _errno(fs.rename, "/flash/a.txt", "/abcde../victim.toml") == errno.ENOENT
    assert _errno(fs.rename, "/flash/a.txt", "/RN_long_name.txt") == errno.ENODEV
    assert (outside / "victim.toml").read_bytes() == b"precious"
    assert fs.read_bytes("/flash/a.txt") == b"mine"
    # nothing can be created in /, nothing outside /flash exists
    for path in ("/t.py", "/sub", "/flashy"):
        assert _errno(fs.mkdir, path) == errno.ENODEV
        assert _errno(fs.open, path, "w") == errno.ENODEV
    assert _errno(fs.open, "/etc/passwd", "r") == errno.ENOENT
    assert _errno(fs.remove, "/etc/passwd") == errno.ENOENT
    assert _errno(fs.rmdir, "/flashy") == errno.ENOENT
    assert fs.listdir("/") == ["flash"]
    # ".." anywhere is normalised away before the mapping; the mapping refuses what is left
    assert fs.abspath("/flash", "../../x") == "/x"
    assert _errno(fs._host, "/flash/../x") == errno.ENOENT
    assert sorted(os.listdir(outside)) == ["flash", "victim.toml"]


def test_symbolic_links_in_the_host_directory_lead_nowhere(mirrored):
    fs, flash, outside = mirrored
    os.symlink(outside / "victim.toml", flash / "link.toml")
    os.symlink(outside, flash / "up")
    fs.reload()
    assert not fs.exists("/flash/link.toml") and not fs.exists("/flash/up")
    # writing a file whose host path is a link out of the directory is refused
    fs.write_bytes("/flash/b.txt", b"x")
    os.remove(flash / "b.txt")
    os.symlink(outside / "victim.toml", flash / "b.txt")
    assert _errno(fs.write_bytes, "/flash/b.txt", b"evil") == errno.EACCES
    assert (outside / "victim.toml").read_bytes() == b"precious"


def test_a_script_on_the_camera_cannot_write_outside_flash(tmp_path):
    flash = tmp_path / "flash"
    (tmp_path / "victim.toml").write_bytes(b"precious")
    url = f"emu://nicla?flash={flash}&uid=3E0031001951333032390FFF"
    with open_transport(url) as t:
        t.exec("import os\nf = open('/flash/a.txt', 'w')\nf.write('x')\nf.close()")
        for code in ("os.mkdir('/abcde..')", "open('/t.py', 'w')", "os.mkdir('/sub')",
                     "os.rename('/flash/a.txt', '/abcde../victim.toml')"):
            with pytest.raises(RemoteError) as info:
                t.exec(code)
            assert "OSError" in str(info.value)
        assert "ENODEV" in _remote(t, "os.mkdir('/sub')") or "19" in _remote(t, "os.mkdir('/sub')")
        assert t.eval("sorted(os.listdir('/'))") == ["flash"]
    assert (tmp_path / "victim.toml").read_bytes() == b"precious"
    assert (flash / "a.txt").read_bytes() == b"x"


def _remote(t, code):
    try:
        t.exec(code)
    except RemoteError as exc:
        return str(exc)
    return ""
