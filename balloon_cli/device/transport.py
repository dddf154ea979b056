"""A MicroPython raw-REPL client over an injected pyserial port.

Everything rests on two primitives: :meth:`Transport.exec` (run code, return what it printed)
and :meth:`Transport.eval` (the device prints ``repr(expr)``, the host ``ast.literal_eval``\\ s
it). File transfer, hashing and resets are written once on top of them.

Byte protocol (MicroPython ``shared/runtime/pyexec.c``, device.md §3):

* ``\\r\\x03\\x03`` interrupts a running script; ``\\r\\x01`` enters the raw REPL, which answers
  ``raw REPL; CTRL-B to exit\\r\\n>``.
* raw-paste: ``\\x05A\\x01`` → ``R\\x01`` + window (u16 LE) + ``\\x01``; the host never has more
  than the granted window in flight, each ``\\x01`` grants another window; ``\\x04`` ends the code
  and the device echoes ``\\x04``. ``R\\x00`` means "not supported": fall back to plain raw mode
  (code + ``\\x04``, device answers ``OK``).
* the reply is ``stdout \\x04 traceback \\x04 >``.
"""

from __future__ import annotations

import ast
import contextlib
import logging
import re
import struct
import time
from typing import Callable

import serial

from . import ports as _ports
from .errors import ConnectionLost, DeviceError, DeviceTimeout, ProtocolError, RemoteError

log = logging.getLogger(__name__)
from .fsops import FileEntry, FilesystemOps

RAW_BANNER = b"raw REPL; CTRL-B to exit\r\n"
DEFAULT_TIMEOUT = 10.0
_POLL = 0.05  # seconds one port.read() may block; deadlines are enforced around it
_ANSI = re.compile(rb"\x1b\[[0-9;?]*[ -/]*[@-~]")

OutputCallback = Callable[[bytes], None]


def strip_ansi(data: bytes) -> bytes:
    """Remove ANSI escape sequences (the firmware colours its warnings red).

    Example:
        >>> strip_ansi(b"\\x1b[31mWARNING: x\\x1b[0m")
        b'WARNING: x'
    """
    return _ANSI.sub(b"", data)


def clean_output(data: bytes) -> bytes:
    """What a script printed, as the host wants it: ANSI stripped and ``\\r\\n`` → ``\\n``."""
    return strip_ansi(data).replace(b"\r\n", b"\n")


#: A raw-REPL error section longer than this is taken for output after a corrupted \x04.
_MAX_TRACEBACK = 16384


class _OutputFilter:
    """Streams stdout chunks to a callback, cleaned, without splitting ``\\r\\n`` or escapes."""

    def __init__(self, callback: OutputCallback) -> None:
        self._callback = callback
        self._held = b""

    def feed(self, data: bytes) -> None:
        data = self._held + data
        cut = len(data)
        esc = data.rfind(b"\x1b")
        if esc != -1 and not _ANSI.match(data, esc):
            cut = esc
        if data[:cut].endswith(b"\r"):
            cut -= 1
        self._held = data[cut:]
        if cut:
            self._callback(clean_output(data[:cut]))

    def flush(self) -> None:
        if self._held:
            self._callback(clean_output(self._held))
            self._held = b""


class Transport(FilesystemOps):
    """Raw-REPL session with a MicroPython board over an open pyserial port.

    Args:
        port: an open pyserial port object (``serial.serial_for_url(...)``); the transport owns
            it from now on and closes it in :meth:`close`.
        timeout: seconds of silence from the camera before :class:`DeviceTimeout`.
        serial_number: USB serial used by :meth:`reconnect` (default: read from the port).
        raw_paste: try raw-paste mode first (falls back by itself when unsupported).

    Example:
        >>> import serial, balloon_cli.device
        >>> t = Transport(serial.serial_for_url("emu://nicla", timeout=0.05))
        >>> t.enter_raw_repl()
        >>> t.eval("1 + 2")
        3
        >>> t.close()
    """

    def __init__(self, port, *, timeout: float = DEFAULT_TIMEOUT, serial_number: str | None = None,
                 raw_paste: bool = True, list_ports: _ports.ListPorts | None = None) -> None:
        _ports.check_baudrate(getattr(port, "baudrate", _ports.DEFAULT_BAUDRATE))
        self.port = port
        self.timeout = timeout
        self.use_raw_paste = raw_paste
        self.list_ports = list_ports
        self.serial_number = serial_number or _serial_number_of(port, list_ports)
        self.in_raw_repl = False
        self._rx = bytearray()
        if getattr(port, "timeout", None) != _POLL:
            port.timeout = _POLL

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self) -> "Transport":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Leave the raw REPL (best effort) and close the port."""
        try:
            if self.in_raw_repl and self.port.is_open:
                self._write(b"\r\x02")  # ctrl-B: back to the friendly REPL
        except DeviceError:
            pass
        finally:
            self.in_raw_repl = False
            try:
                self.port.close()
            except (serial.SerialException, OSError):
                pass

    # -- low-level I/O ------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            self.in_raw_repl = False
            raise ConnectionLost(f"lost the connection to the camera: {exc}",
                                 "check the USB cable; after a reset, reconnect") from None

    def _waiting(self, what: str) -> int:
        """``port.in_waiting``, with a dropped link turned into :class:`ConnectionLost`."""
        try:
            return self.port.in_waiting
        except (serial.SerialException, OSError) as exc:
            self.in_raw_repl = False
            raise ConnectionLost(f"lost the connection to the camera while waiting for {what}: "
                                 f"{exc}", "check the USB cable; after a reset, reconnect") from None

    def _fill(self, deadline: float, what: str, timeout: float) -> bool:
        """Read what is available (waiting up to one poll); False when ``deadline`` passed."""
        if time.monotonic() >= deadline:
            raise DeviceTimeout(
                f"no answer from the camera within {timeout:g} s while waiting for {what}",
                "a script may still be running or the port is not a MicroPython REPL; "
                "interrupt it (Ctrl-C) or reset the camera",
            )
        try:
            waiting = self.port.in_waiting
            data = self.port.read(waiting if waiting else 1)
        except (serial.SerialException, OSError) as exc:
            self.in_raw_repl = False
            raise ConnectionLost(f"lost the connection to the camera while waiting for {what}: {exc}",
                                 "check the USB cable; after a reset, reconnect") from None
        self._rx += data
        return bool(data)

    def _read_until(self, ending: bytes, what: str, timeout: float | None = None,
                    on_data: _OutputFilter | None = None, keep: bool = True,
                    cap: int | None = None) -> bytes | None:
        """Bytes up to and including ``ending``; ``timeout`` is the allowed silence.

        With ``cap`` (and no ``on_data``): None, with nothing consumed, as soon as more than
        ``cap`` bytes are waiting without ``ending``.

        With ``on_data`` and ``keep=False``, bytes handed to ``on_data`` are not kept (a long
        stream does not pile up in memory): only ``ending`` is returned.
        """
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        start = fed = 0
        while True:
            found = self._rx.find(ending, start)
            if found != -1:
                end = found + len(ending)
                data = bytes(self._rx[:end])
                del self._rx[:end]
                if on_data is not None and found > fed:
                    on_data.feed(data[fed:found])
                if on_data is not None and not keep:
                    return data[found:]  # all before the ending went to on_data
                return data
            if on_data is not None:
                safe = len(self._rx) - (len(ending) - 1)
                if safe > fed:
                    on_data.feed(bytes(self._rx[fed:safe]))
                    fed = safe
                if not keep and fed:
                    del self._rx[:fed]
                    fed = 0
            elif cap is not None and len(self._rx) > cap:
                return None
            start = max(0, len(self._rx) - len(ending) + 1)
            if self._fill(deadline, what, timeout):
                deadline = time.monotonic() + timeout

    def _read_exact(self, n: int, what: str, timeout: float | None = None) -> bytes:
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while len(self._rx) < n:
            self._fill(deadline, what, timeout)
        data = bytes(self._rx[:n])
        del self._rx[:n]
        return data

    def _discard_input(self) -> None:
        self._rx.clear()
        try:
            self.port.reset_input_buffer()
        except (serial.SerialException, OSError):
            pass

    # -- REPL modes ------------------------------------------------------------------------------
    def enter_raw_repl(self, soft_reset: bool = False, timeout: float | None = None) -> None:
        """Stop whatever runs and enter the raw REPL; optionally soft-reset for a clean VM.

        On OpenMV 4.x, interrupting ``main.py`` soft-reboots the board first, so this waits up to
        ``timeout`` (default: the transport timeout) and retries once.
        """
        timeout = self.timeout if timeout is None else timeout
        for attempt in range(2):
            self._write(b"\r\x03\x03")  # ctrl-C twice: interrupt a running program
            self._discard_input()
            self._write(b"\r\x01")  # ctrl-A: enter raw REPL
            try:
                wait = timeout if attempt else min(timeout, 3.0)
                self._read_until(RAW_BANNER + b">", "the raw REPL prompt", wait)
                break
            except DeviceTimeout:
                if attempt:
                    raise
        self.in_raw_repl = True
        if soft_reset:
            self.soft_reset()

    def exit_raw_repl(self) -> None:
        """Back to the friendly REPL (``>>>``)."""
        self._write(b"\r\x02")  # ctrl-B: leave raw REPL
        self.in_raw_repl = False

    def interrupt(self, timeout: float | None = None) -> None:
        """Ctrl-C a running command and resynchronise at the raw REPL prompt."""
        self.in_raw_repl = False
        self.enter_raw_repl(timeout=timeout)

    def soft_reset(self) -> None:
        """Ctrl-D: restart the VM (boot.py runs again, main.py does not), stay in raw mode."""
        if not self.in_raw_repl:
            self.enter_raw_repl()
        self._write(b"\x04")  # ctrl-D on an empty raw line: soft reset
        try:
            self._read_until(b"soft reboot\r\n", "the soft reboot")
            self._read_until(RAW_BANNER + b">", "the raw REPL prompt after the soft reboot")
        except DeviceError:
            self.in_raw_repl = False
            raise

    # -- the two primitives ------------------------------------------------------------------
    def exec_raw(self, code: str | bytes, timeout: float | None = None,
                 on_output: OutputCallback | None = None,
                 keep_output: bool = True) -> tuple[bytes, bytes]:
        """Run code; return the raw (stdout, traceback) byte strings as the device sent them.

        ``keep_output=False`` (with ``on_output``) streams stdout without keeping it: the
        returned stdout is then empty (all of it went to ``on_output``).
        """
        if not self.in_raw_repl:
            self.enter_raw_repl()
        data = code.encode("utf-8") if isinstance(code, str) else bytes(code)
        try:
            self._send_code(data)
            stream = _OutputFilter(on_output) if on_output else None
            keep = keep_output or stream is None
            out = self._read_until(b"\x04", "the end of the script's output", timeout, stream,
                                   keep)[:-1]
            while True:
                # The reply ends "\x04 <traceback> \x04 >". A \x04 not followed by that
                # was a corrupted output byte (one bit flip turns "D" into \x04): what came
                # after it is more output (and the line it hit fails its check later).
                err = self._read_until(b"\x04", "the end of the traceback", timeout,
                                       cap=_MAX_TRACEBACK)
                if err is not None:
                    after = self._read_exact(1, "the raw REPL prompt", timeout)
                    if after == b">":
                        err = err[:-1]
                        break
                    self._rx[:0] = after  # it starts the next part, whatever that is
                    more = err[:-1]
                else:  # longer than any traceback: output, up to the next \x04
                    more = bytes(self._rx)
                    self._rx.clear()
                if stream is not None:
                    stream.feed(more)
                out += more if keep else b""
                if err is None:
                    out += self._read_until(b"\x04", "the end of the script's output", timeout,
                                            stream, keep)[:-1]
            if stream is not None:
                stream.flush()
        except (DeviceError, KeyboardInterrupt):
            self.in_raw_repl = False  # resynchronise (ctrl-C, ctrl-A) before the next command
            raise
        return out, err

    def exec(self, code: str | bytes, timeout: float | None = None,
             on_output: OutputCallback | None = None, keep_output: bool = True) -> bytes:
        """Run code on the camera and return what it printed (ANSI stripped, ``\\n`` line ends).

        Args:
            code: MicroPython source, any number of lines.
            timeout: seconds of silence allowed (default: the transport's).
            on_output: called with output chunks as they arrive (long-running scripts).
            keep_output: False to not keep what went to ``on_output`` (long streams); the
                return value is then empty.

        Raises:
            RemoteError: the code raised; carries the device's traceback and last line.
            DeviceTimeout, ConnectionLost, ProtocolError: the link failed.

        Example:
            >>> t.exec("print('hi')")  # doctest: +SKIP
            b'hi\\n'
        """
        out, err = self.exec_raw(code, timeout, on_output, keep_output)
        if err.strip():
            raise RemoteError(clean_output(err).decode("utf-8", "replace"), clean_output(out))
        return clean_output(out)

    def eval(self, expr: str, timeout: float | None = None):
        """Evaluate an expression on the camera; the value comes back through ``repr``.

        The device prints ``len(repr(value))`` and ``repr(value)``; a length mismatch (bytes
        dropped or inserted on the link) raises :class:`ProtocolError` instead of returning a
        wrong value. A flipped bit inside a digit cannot be detected at this level.

        Example:
            >>> t.eval("[1, 'a', b'\\\\x00']")  # doctest: +SKIP
            [1, 'a', b'\\x00']
        """
        # the length prefix catches bytes lost or inserted on the link (the REPL has no checksum)
        code = f"_bv=repr({expr})\nprint(len(_bv),_bv)\ndel _bv"
        text = self.exec(code, timeout).decode("utf-8", "replace").strip()
        length, _, value = text.partition(" ")
        if not length.isdigit() or int(length) != len(value):
            raise ProtocolError(f"garbled answer from the camera to {expr!r}: {text[:80]!r}",
                                "the link may be noisy; retry")
        try:
            return ast.literal_eval(value)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            raise ProtocolError(f"could not parse the camera's answer to {expr!r}: {text[:80]!r}",
                                "the link may be noisy; retry") from None

    def _send_code(self, data: bytes) -> None:
        self._discard_input()  # at the prompt nothing is pending; anything here is stale
        if self.use_raw_paste:
            self._write(b"\x05A\x01")  # ctrl-E 'A' ctrl-A: request raw-paste mode
            head = self._read_exact(2, "the raw-paste answer")
            if head == b"R\x01":
                self._raw_paste_write(data)
                return
            if head == b"R\x00":
                # understood but unsupported: the device is back at its '>' prompt
                self._read_until(b">", "the raw REPL prompt")
            elif head == b"ra":
                # firmware without raw-paste took our bytes as code; ctrl-A re-printed the banner
                self._read_until(b"w REPL; CTRL-B to exit\r\n>", "the raw REPL prompt")
            else:
                raise ProtocolError(f"unexpected answer to the raw-paste request: {head!r}",
                                    "the link may be noisy, or the port is not a MicroPython REPL")
            log.info("the camera has no raw-paste mode (answered %r): plain raw REPL from now",
                     head)
            self.use_raw_paste = False
        for i in range(0, len(data), 256):
            self._write(data[i:i + 256])
        self._write(b"\x04")  # ctrl-D: end of code
        ok = self._read_exact(2, "the raw REPL 'OK'")
        if ok != b"OK":
            raise ProtocolError(f"the camera did not accept the code (answered {ok!r})",
                                "the link may be noisy; retry")

    def _raw_paste_write(self, data: bytes) -> None:
        window = struct.unpack("<H", self._read_exact(2, "the raw-paste window size"))[0]
        if not 0 < window <= 32768:
            raise ProtocolError(f"implausible raw-paste window {window}", "the link may be noisy; retry")
        remaining = window  # the window-size message grants the first window
        sent = 0
        while sent < len(data):
            while remaining == 0 or self._rx or self._waiting("raw-paste flow control"):
                flow = self._read_exact(1, "raw-paste flow control")
                if flow == b"\x01":
                    remaining += window  # the device freed another window
                elif flow == b"\x04":
                    self._write(b"\x04")  # the device ended the paste early: acknowledge
                    return
                else:
                    raise ProtocolError(f"unexpected byte {flow!r} during raw-paste",
                                        "the link may be noisy; retry")
            chunk = data[sent:sent + remaining]
            self._write(chunk)
            sent += len(chunk)
            remaining -= len(chunk)
        self._write(b"\x04")  # ctrl-D: end of data
        # the acknowledgement comes before the code runs: kilobytes of anything else mean
        # the camera is not in the paste any more (it reset and its main.py is talking)
        ack = self._read_until(b"\x04", "the camera to accept the pasted code", cap=4096)
        if ack is None or ack.strip(b"\x01") != b"\x04":
            raise ProtocolError(f"unexpected bytes after raw-paste: {(ack or self._rx)[:40]!r}",
                                "retry")

    # -- resets -----------------------------------------------------------------------------------
    def hard_reset(self) -> None:
        """``machine.reset()``: the camera reboots and runs main.py; the port drops and is closed.

        Call :meth:`reconnect` to talk to it again.
        """
        if not self.in_raw_repl:
            self.enter_raw_repl()
        try:
            self._send_code(b"import machine\nmachine.reset()")
        except (ConnectionLost, DeviceTimeout, ProtocolError):
            pass  # the reset can cut the link before the acknowledgement arrives
        self.in_raw_repl = False
        self._rx.clear()
        try:
            self.port.close()
        except (serial.SerialException, OSError):
            pass

    def reconnect(self, timeout: float = 10.0, enter_raw: bool = True) -> None:
        """Reopen the camera after a reset, finding it again by its USB serial number.

        Args:
            timeout: how long to wait for the port to come back.
            enter_raw: also interrupt main.py and enter the raw REPL.

        Raises:
            DeviceError: the camera did not come back in time.
        """
        deadline = time.monotonic() + timeout
        last_error: Exception | None = None
        while True:
            try:
                self._reopen()
                break
            except DeviceError as exc:
                last_error = exc
            if time.monotonic() >= deadline:
                raise DeviceError(f"the camera (serial {self.serial_number}) did not come back within {timeout:g} s",
                                  "check the cable, or press the camera's reset button") from last_error
            time.sleep(0.05)  # polling for USB re-enumeration of real hardware
        self._rx.clear()
        self.in_raw_repl = False
        if enter_raw:
            self.enter_raw_repl()

    def _reopen(self) -> None:
        if getattr(self.port, "emulator", None) is not None:
            try:  # an emulated port re-attaches to its own board
                self.port.close()
                self.port.open()
            except serial.SerialException as exc:
                raise DeviceError(str(exc)) from None
            return
        if not self.serial_number:
            # no USB serial (a pty such as `balloon emulate`'s, or a port whose USB details
            # are hidden): the same device name is the only way back
            name = getattr(self.port, "port", None)
            if not name:
                raise DeviceError("cannot reconnect: the port has no USB serial number or name",
                                  "reopen it by name")
            with contextlib.suppress(serial.SerialException, OSError):
                self.port.close()
            self.port = _ports.open_port(name, getattr(self.port, "baudrate",
                                                       _ports.DEFAULT_BAUDRATE), timeout=_POLL)
            return
        device = _ports.find_by_serial(self.serial_number, self.list_ports)
        if device is None:
            raise DeviceError(f"no camera with serial {self.serial_number} is connected")
        port = _ports.open_port(device, getattr(self.port, "baudrate", _ports.DEFAULT_BAUDRATE), timeout=_POLL)
        self.port = port


def _serial_number_of(port, list_ports) -> str | None:
    info = getattr(port, "port_info", None)
    if info is not None:
        try:
            return info.serial_number
        except (serial.SerialException, AttributeError):
            return None
    name = getattr(port, "port", None)
    if not name or "://" in str(name):
        return None
    try:
        for camera in _ports.list_cameras(list_ports):
            if camera.device == name:
                return camera.serial_number
    except Exception:  # noqa: BLE001 - enumeration problems must not block opening a port
        return None
    return None


def open_transport(port: str | None = None, *, baudrate: int = _ports.DEFAULT_BAUDRATE,
                   timeout: float = DEFAULT_TIMEOUT, soft_reset: bool = False, enter_raw: bool = True,
                   env=None, list_ports: _ports.ListPorts | None = None) -> Transport:
    """Choose, open and enter the raw REPL of the camera.

    Args:
        port: a device path, any pyserial URL (``emu://nicla?video=clip.mp4``), or None/"auto"
            for ``$BALLOON_PORT`` then auto-detection.
        baudrate: 115200; 1200, 921600 and 12000000 are refused (bootloader / IDE mode).
        soft_reset: start from a fresh VM (Ctrl-D) after entering the raw REPL.

    Example:
        >>> with open_transport("emu://nicla") as t:
        ...     t.exec("print(6 * 7)")
        b'42\\n'
    """
    _ports.check_baudrate(baudrate)
    device = _ports.choose_port(port, env=env, list_ports=list_ports)
    serial_port = _ports.open_port(device, baudrate, timeout=_POLL)
    transport = Transport(serial_port, timeout=timeout, list_ports=list_ports)
    if enter_raw:
        try:
            transport.enter_raw_repl(soft_reset=soft_reset)
        except BaseException:
            transport.close()
            raise
    return transport
