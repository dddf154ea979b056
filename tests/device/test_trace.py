"""`balloon --trace`: every byte on the link, both ways, as hex and text."""

from __future__ import annotations

from balloon_cli.device import ports
from balloon_cli.device.trace import TracedPort, format_bytes, set_trace


def test_format_bytes_is_a_hexdump_with_direction_and_offset():
    lines = format_bytes(">", 16, b"\r\x03\x03import os\nprint(1)")
    assert lines[0] == ("> 00000010  0d 03 03 69 6d 70 6f 72 74 20 6f 73 0a 70 72 69  "
                        "|...import os.pri|")
    assert lines[1].startswith("> 00000020  6e 74 28 31 29") and lines[1].endswith("|nt(1)|")


def test_trace_to_a_file_shows_both_directions(cli, tmp_path):
    log = tmp_path / "trace.log"
    r = cli("--trace", log, "gains", "--port", "emu://nicla", "--profile", tmp_path / "p.toml",
            "--settle", "0.1", "--lock", "0.1")
    assert r.exit_code == 0, r.stderr
    lines = log.read_text().splitlines()
    assert lines[0].startswith("> 00000000  0d 03 03")      # Ctrl-C, Ctrl-C: stop what runs
    assert any(x.startswith("< ") and "raw REPL" in x for x in lines)
    assert any(x.startswith("> ") for x in lines[1:])
    # without --trace, ports are not wrapped (and the next command is not traced)
    r = cli("ports")
    port = ports.open_port("emu://nicla")
    try:
        assert not isinstance(port, TracedPort)
    finally:
        port.close()


def test_a_traced_port_forwards_everything_else():
    seen = []
    set_trace(seen.append)
    try:
        port = ports.open_port("emu://nicla")
        assert isinstance(port, TracedPort)
        port.timeout = 0.2            # set on the real port
        assert port.timeout == 0.2 and port.is_open
        port.write(b"\r\x03")
        port.close()
    finally:
        set_trace(None)
    assert seen and seen[0].startswith("> 00000000  0d 03")
