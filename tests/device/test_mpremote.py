"""Conformance: mpremote 1.29.0 drives the emulator over a real pseudo-terminal."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import mpremote as _mpremote  # noqa: F401  (the test extra pins it: broken = fail, not skip)
import pytest

from balloon_cli.device.emulator import serve_pty


def mpremote(path: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mpremote", "connect", path, *args],
                          capture_output=True, timeout=60, check=False)


@pytest.fixture
def server():
    with serve_pty() as s:
        yield s


def test_exec_ls_and_cp(server, tmp_path):
    assert server.path.startswith("/dev/")
    run = mpremote(server.path, "exec", "print(6 * 7)")
    assert run.returncode == 0, run.stderr
    assert run.stdout == b"42\r\n"

    local = tmp_path / "hello.py"
    local.write_bytes(b"print('hello from the host')\n" * 40)
    run = mpremote(server.path, "fs", "cp", str(local), ":hello.py")
    assert run.returncode == 0, run.stderr
    assert server.board.fs.read_bytes("hello.py") == local.read_bytes()

    run = mpremote(server.path, "fs", "ls")
    assert run.returncode == 0, run.stderr
    listing = run.stdout.decode()
    for name in (".openmv_disk", "README.txt", "main.py", "hello.py"):
        assert name in listing
    assert f"{len(local.read_bytes())} hello.py" in listing

    run = mpremote(server.path, "fs", "sha256sum", ":hello.py")
    assert hashlib.sha256(local.read_bytes()).hexdigest() in run.stdout.decode()
