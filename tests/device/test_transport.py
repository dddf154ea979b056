"""The raw-REPL transport against the emulated camera (``emu://``)."""

from __future__ import annotations

import hashlib

import pytest
import serial

from balloon_cli.device import (ConnectionLost, DeviceError, DeviceTimeout, RemoteError, Transport,
                                open_transport)
from balloon_cli.device.transport import clean_output, strip_ansi


def test_exec_returns_stdout_with_host_line_ends(transport):
    assert transport.exec("print('hello')\nfor i in range(3):\n    print(i * i)") == b"hello\n0\n1\n4\n"


def test_eval_round_trips_literals(transport):
    value = transport.eval("[1, -2.5, 'ü', b'\\x00\\xff', (None, True), {'k': [3]}]")
    assert value == [1, -2.5, "ü", b"\x00\xff", (None, True), {"k": [3]}]


def test_globals_persist_between_commands(transport):
    transport.exec("x = 41")
    assert transport.eval("x + 1") == 42


def test_device_exception_becomes_remote_error_with_its_last_line(transport):
    with pytest.raises(RemoteError) as info:
        transport.exec("print('before')\ndef f():\n    raise ValueError('bad value')\nf()")
    err = info.value
    assert isinstance(err, DeviceError)
    assert err.exc_type == "ValueError"
    assert err.exc_message == "bad value"
    assert err.last_line == "ValueError: bad value"
    assert err.stdout == b"before\n"
    assert 'File "<stdin>", line 4, in <module>' in err.traceback
    assert 'line 3, in f' in err.traceback


def test_micropython_wording_of_common_errors(transport):
    with pytest.raises(RemoteError, match="name 'nope' isn't defined"):
        transport.exec("nope")
    with pytest.raises(RemoteError) as info:
        transport.exec("import os\nos.remove('missing.txt')")
    assert info.value.last_line == "OSError: [Errno 2] ENOENT"


def test_long_code_goes_through_raw_paste_flow_control(transport):
    lines = [f"v{i} = {i}" for i in range(600)]  # ~6 KB: many 128-byte windows
    transport.exec("\n".join(lines))
    assert transport.use_raw_paste is True
    assert transport.eval("v599 + v1") == 600


def test_falls_back_to_plain_raw_mode_when_device_answers_r00():
    with open_transport("emu://nicla?raw_paste=0", timeout=5.0) as t:
        assert t.exec("print(6 * 7)") == b"42\n"
        assert t.use_raw_paste is False
        lines = [f"w{i} = {i}" for i in range(300)]
        t.exec("\n".join(lines))
        assert t.eval("w299") == 299


def test_ansi_escapes_are_stripped():
    assert strip_ansi(b"\x1b[31mWARNING: x\x1b[0m") == b"WARNING: x"
    assert clean_output(b"a\r\nb\x1b[1;32m!\r\n") == b"a\nb!\n"


def test_streaming_output_callback_gets_everything_in_order(transport):
    chunks = []
    out = transport.exec("for i in range(200):\n    print('line', i)", on_output=chunks.append)
    assert b"".join(chunks) == out
    assert out.splitlines()[-1] == b"line 199"


def test_timeout_gives_a_clear_error_and_ctrl_c_recovers(transport):
    with pytest.raises(DeviceTimeout, match=r"no answer from the camera within 0\.3 s"):
        transport.exec("while True:\n    pass", timeout=0.3)
    transport.interrupt()  # ctrl-C: KeyboardInterrupt in the running loop
    assert transport.eval("'alive'") == "alive"


def test_ctrl_c_interrupts_running_code_with_keyboard_interrupt(transport):
    transport.exec("import time\ncount = 0")
    transport._send_code(b"while True:\n    count += 1\n    time.sleep_ms(1)")
    transport._write(b"\x03")  # ctrl-C while the loop runs
    out = transport._read_until(b"\x04", "stdout")
    err = transport._read_until(b"\x04", "traceback")
    transport._read_until(b">", "prompt")
    assert out == b"\x04"
    assert err.endswith(b"KeyboardInterrupt: \r\n\x04")
    assert transport.eval("count") > 0


def test_soft_reset_clears_the_vm_but_does_not_run_main(transport):
    board = transport.port.emulator
    transport.fs_put("main.py", b"open('ran.txt', 'a').write('x')\n")
    transport.exec("x = 1")
    transport.soft_reset()
    with pytest.raises(RemoteError, match="NameError"):
        transport.exec("x")
    assert not board.fs.exists("ran.txt")
    assert board.boots == 1


def test_hard_reset_runs_main_and_reconnect_finds_the_board(transport):
    board = transport.port.emulator
    transport.fs_put("main.py", b"open('ran.txt', 'a').write('x')\n")
    transport.hard_reset()
    assert not transport.port.is_open
    transport.reconnect(timeout=5.0)
    assert board.boots == 2
    assert transport.fs_get("ran.txt") == b"x"
    assert transport.eval("1 + 1") == 2


def test_hard_reset_drops_the_old_link():
    port = serial.serial_for_url("emu://nicla", timeout=0.05)
    t = Transport(port, timeout=5.0)
    t.enter_raw_repl()
    link = port._link
    t.hard_reset()
    assert not link.alive
    t.close()


def test_fs_put_verifies_and_reports_progress(transport):
    data = bytes(range(256)) * 20
    progress = []
    transport.fs_put("/flash/data.bin", data, chunk_size=1000, progress_callback=lambda d, n: progress.append((d, n)))
    assert progress[0] == (0, len(data)) and progress[-1] == (len(data), len(data))
    assert transport.fs_sha256("data.bin") == hashlib.sha256(data).hexdigest()
    assert transport.fs_get("data.bin", chunk_size=300) == data
    names = {e.name: e for e in transport.fs_ls()}
    assert names["data.bin"].size == len(data) and not names["data.bin"].is_dir
    assert "data.bin.part" not in names


def test_fs_put_replaces_an_existing_file(transport):
    transport.fs_put("main.py", b"print('v1')\n")
    transport.fs_put("main.py", b"print('v2')\n")
    assert transport.port.emulator.fs.read_bytes("main.py") == b"print('v2')\n"


def test_fs_put_verification_failure_leaves_no_file(transport, monkeypatch):
    monkeypatch.setattr(transport, "fs_sha256", lambda path: "0" * 64)
    with pytest.raises(DeviceError, match="verification of new.py failed"):
        transport.fs_put("new.py", b"print(1)\n")
    assert not transport.fs_exists("new.py")
    assert not transport.fs_exists("new.py.part")


def test_fs_ls_rename_remove(transport):
    names = [e.name for e in transport.fs_ls()]
    assert {".openmv_disk", "README.txt", "main.py"} <= set(names)
    transport.fs_put("a.txt", b"a")
    with pytest.raises(RemoteError, match="EEXIST"):
        transport.fs_rename("a.txt", "main.py")  # FAT refuses to overwrite
    transport.fs_rename("a.txt", "b.txt")
    transport.fs_remove("b.txt")
    assert not transport.fs_exists("b.txt")
    with pytest.raises(RemoteError, match="ENOENT"):
        transport.fs_remove("b.txt")


@pytest.mark.parametrize("fault", ["garbage=0.02", "corrupt=0.02", "drop=0.02"])
def test_noisy_link_raises_device_errors_never_crashes_and_recovers(fault):
    outcomes = []
    for seed in range(1, 5):
        try:
            t = open_transport(f"emu://nicla?{fault}&seed={seed}", timeout=1.0)
        except DeviceError:
            outcomes.append("error")  # could not enter the raw REPL: a clean, typed failure
            continue
        with t:
            for i in range(10):
                try:
                    value = t.eval(f"{i} * 3")
                    if fault != "corrupt=0.02":  # a flipped bit in a digit is undetectable
                        assert value == i * 3  # drops and insertions are caught by eval's length check
                    outcomes.append("ok")
                except DeviceError:
                    outcomes.append("error")  # anything else (struct.error, ValueError…) fails the test
    assert "ok" in outcomes and "error" in outcomes
    recovered = any(a == "error" and b == "ok" for a, b in zip(outcomes, outcomes[1:]))
    assert recovered, outcomes


def test_link_cut_after_n_bytes_is_connection_lost():
    with pytest.raises(ConnectionLost, match="lost the connection to the camera"):
        with open_transport("emu://nicla?disconnect_after=1000", timeout=2.0) as t:
            for _ in range(100):
                t.exec("print('x' * 20)")


@pytest.mark.parametrize("baud", [1200, 921_600, 12_000_000])
def test_refuses_bootloader_and_ide_baud_rates(baud):
    with pytest.raises(DeviceError, match=f"refusing to open the camera at {baud} baud") as info:
        open_transport("emu://nicla", baudrate=baud)
    assert "115200" in info.value.hint


def test_transport_refuses_an_injected_port_at_ide_baud():
    port = serial.serial_for_url("emu://nicla", baudrate=921_600, timeout=0.05)
    with pytest.raises(DeviceError, match="IDE debug protocol"):
        Transport(port)
    port.close()


def test_unknown_emu_option_is_a_device_error_naming_valid_ones():
    with pytest.raises(DeviceError, match="unknown option 'bogus'.*valid options"):
        open_transport("emu://nicla?bogus=1")


def test_a_stray_ctrl_d_in_the_output_is_not_taken_for_its_end(transport):
    """One flipped bit turns "D" into \\x04, the raw REPL's end-of-output byte: the rest of
    the output must still arrive as output, not as a 'traceback' (nor be lost)."""
    assert transport.exec("print('ab\\x04cd')\nprint('after')") == b"abcd\nafter\n"
    with pytest.raises(RemoteError) as info:  # a real traceback after a stray \x04 still is one
        transport.exec("print('x\\x04y')\nraise ValueError('late')")
    assert info.value.last_line == "ValueError: late" and info.value.stdout == b"xy\n"
    chunks: list[bytes] = []
    code = "print('\\x04')\nfor i in range(3000):\n    print('line', i)\nprint('end')"
    out = transport.exec(code, on_output=chunks.append, keep_output=False)  # > 16 KB after it
    text = b"".join(chunks) + out
    assert text.count(b"line ") == 3000 and text.endswith(b"end\n")
    assert transport.eval("1 + 1") == 2  # and the session is still in step
