"""The emulated Nicla's header UART (UART4) and the wire to the robot's flight controller.

A :class:`UartWire` is the cable between the camera's UART4 pins and whatever is plugged on
the other end. It belongs to the board (``board.uart``) and outlives soft and hard resets,
like a cable does; what a reset clears is the camera's UART *peripheral* (its baud rate and
RX buffer), which the firmware does with :meth:`UartWire.reset_peripheral` on every boot
(the STM32 port's ``uart_deinit_all()``).

Camera side (the fake ``machine.UART``/``pyb.UART``, in the firmware's thread):

* :meth:`~UartWire.configure` / :meth:`~UartWire.deinit`: ``UART.init()`` / ``deinit()``.
* :meth:`~UartWire.transmit`: ``UART.write()``. Synchronous like the STM32 port: it returns
  after the bytes are clocked out (``len * frame_bits / baud`` seconds of the board's
  *virtual* clock, 10 bits a byte at 8N1) and, with no flow control, never waits for a
  receiver: with no host end attached the bytes are lost (:attr:`~UartWire.tx_lost`). A
  UART that was never initialised transmits nothing and answers None (the STM32 port's
  TX-ready flag never rises: EAGAIN).
* :meth:`~UartWire.receive`, :meth:`~UartWire.receive_line`, :meth:`~UartWire.rx_any`: the
  RX buffer, ``read_buf_len`` bytes (default 64). A byte arriving when it is full is lost
  (:attr:`~UartWire.rx_overflow`); one arriving while the UART is not initialised too
  (:attr:`~UartWire.rx_disabled`).

Host side: :meth:`UartWire.attach` plugs in a :class:`UartLink` (the same surface as the USB
``board.Link``: ``read(size, timeout)``, ``write()``, ``in_waiting``, ``set_baudrate()``,
``close()``), replacing any host end plugged in before (a header takes one plug). Per link:

* fault injection (:class:`~balloon_cli.device.emulator.faults.Faults`) on the camera→host
  bytes, applied as they are read, as on the USB link;
* a receive buffer of :data:`HOST_BUFFER_LIMIT` bytes (an OS tty buffer's worth). When it is
  full, *newer* bytes are dropped, as a Linux tty's line discipline drops characters that
  arrive while its buffer is full (:attr:`~UartWire.host_overflow` counts them);
* a baud rate (None: whatever the camera uses). If it differs from the camera's, every byte
  arrives garbled, in both directions, deterministically (:func:`garble`): the receiver
  samples each 8N1 frame at its own bit rate, as a real UART at the wrong ``--baud`` does.
  Only baud rates are compared (both ends are taken to be 8 data bits, no parity).

Host→camera bytes land in the camera's RX buffer at once (no wall-clock pacing).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from .faults import FaultInjector, Faults
from .signals import LinkDown

if TYPE_CHECKING:
    from .board import Emulator

#: The only UART on the Nicla Vision's header.
UART_BUS = 4
#: ``read_buf_len`` when ``UART.init()`` does not say.
DEFAULT_READ_BUF_LEN = 64
#: Bytes a host end buffers before newer ones are dropped (like an OS tty buffer).
HOST_BUFFER_LIMIT = 64 * 1024

DataCallback = Callable[[bytes], None]


@dataclass(frozen=True)
class UartConfig:
    """The UART peripheral's settings (``UART.init()``'s arguments).

    Attributes:
        baudrate: bits per second.
        bits: data bits (7, 8 or 9), parity excluded.
        parity: None, 0 (even) or 1 (odd).
        stop: stop bits (1 or 2).
        timeout: ms a read waits for its first byte.
        timeout_char: ms a read waits between bytes (kept for ``repr``; reads do not use it).
        read_buf_len: bytes the RX buffer holds.
    """

    baudrate: int
    bits: int = 8
    parity: int | None = None
    stop: int = 1
    timeout: int = 0
    timeout_char: int = 0
    read_buf_len: int = DEFAULT_READ_BUF_LEN

    @property
    def frame_bits(self) -> int:
        """Bits on the wire per byte: start, data, parity, stop (10 at 8N1)."""
        return 1 + self.bits + (self.parity is not None) + self.stop

    def transmit_ms(self, nbytes: int) -> float:
        """Milliseconds `nbytes` take to clock out at this baud rate."""
        return nbytes * self.frame_bits * 1000.0 / self.baudrate


_GARBLE_TABLES: dict[tuple[int, int], bytes] = {}


def garble(data: bytes, sent_baud: int, read_baud: int) -> bytes:
    """What a UART at `read_baud` reads from `data` sent at `sent_baud`, byte for byte.

    Each byte is one 8N1 frame (start bit 0, data bits LSB first, stop bit 1, then idle
    line, 1). The receiver starts at the start bit's falling edge and samples data bit ``i``
    at the centre of *its* bit ``i + 1``, i.e. at ``(i + 1.5) * sent_baud / read_baud`` of
    the sender's bit times. One byte in gives one byte out (a real receiver may also see
    more or fewer frames); framing errors are not reported (a tty without ``INPCK`` passes
    the byte on). Rates within about 5 % of each other read correctly, as on real UARTs.

    Example:
        >>> garble(b"A", 115200, 115200)
        b'A'
        >>> garble(b"\\x0f", 115200, 9600)   # samples far beyond the frame: idle line
        b'\\xff'
    """
    if sent_baud == read_baud:
        return bytes(data)
    table = _GARBLE_TABLES.get((sent_baud, read_baud))
    if table is None:
        out = bytearray(256)
        for byte in range(256):
            value = 0
            for i in range(8):
                k = ((2 * i + 3) * sent_baud) // (2 * read_baud)  # the sender's bit sampled
                level = 0 if k == 0 else (byte >> (k - 1)) & 1 if k <= 8 else 1
                value |= level << i
            out[byte] = value
        table = _GARBLE_TABLES[(sent_baud, read_baud)] = bytes(out)
    return bytes(data).translate(table)


class UartWire:
    """The wire between the camera's UART4 and its host end (thread-safe).

    Args:
        board: the board whose virtual clock transmitting advances (``board.hardware.clock``
            at the time of each write); None: no clock (tests).

    Attributes:
        tx_bytes: bytes the camera transmitted.
        tx_lost: of those, bytes lost because no host end was attached.
        host_overflow: of those, bytes lost because the host end's buffer was full.
        rx_bytes: bytes that reached the camera's RX buffer.
        rx_overflow: bytes lost because the RX buffer was full.
        rx_disabled: bytes lost because the camera's UART was not initialised.

    Example:
        >>> wire = UartWire()
        >>> robot = wire.attach()
        >>> wire.configure(UartConfig(115200))
        >>> wire.transmit(b"F,1\\n"), robot.read(16, 0)
        (4, b'F,1\\n')
    """

    def __init__(self, board: "Emulator | None" = None) -> None:
        self._board = board
        self._cv = threading.Condition()
        self._config: UartConfig | None = None
        self._rx = bytearray()
        self._host: UartLink | None = None
        self.tx_bytes = self.tx_lost = self.host_overflow = 0
        self.rx_bytes = self.rx_overflow = self.rx_disabled = 0

    # -- camera side -----------------------------------------------------------------------------
    @property
    def config(self) -> UartConfig | None:
        """The peripheral's settings; None while it is not initialised."""
        return self._config

    def configure(self, config: UartConfig) -> None:
        """``UART.init()``: apply `config`; the RX buffer is reallocated (emptied)."""
        if config.baudrate <= 0:
            raise ValueError(f"baudrate must be positive, got {config.baudrate}")
        with self._cv:
            self._config = config
            self._rx.clear()

    def deinit(self) -> None:
        """``UART.deinit()``: the peripheral stops; what it had received is gone."""
        with self._cv:
            self._config = None
            self._rx.clear()

    #: A reset of the camera (soft or hard) de-initialises its UARTs; the wire stays.
    reset_peripheral = deinit

    def transmit(self, data: bytes) -> int | None:
        """``UART.write()``: send `data` to the host end, if any; the byte count, or None if
        the UART is not initialised. Advances the board's virtual clock by the transmit time.
        """
        data = bytes(data)
        deliver: tuple[DataCallback, bytes] | None = None   # called after the lock
        with self._cv:
            config = self._config
            if config is None:
                return None
            self.tx_bytes += len(data)
            link = self._host
            if link is None:
                self.tx_lost += len(data)
            elif data:
                delivered = link._arrive(garble(data, config.baudrate,
                                                link.baudrate or config.baudrate))
                if delivered is not None:
                    deliver = (link.on_data, delivered)
            self._cv.notify_all()
        if deliver is not None:
            deliver[0](deliver[1])
        hardware = getattr(self._board, "hardware", None)
        if hardware is not None and data:
            hardware.clock.advance(config.transmit_ms(len(data)))
        return len(data)

    def rx_any(self) -> int:
        """``UART.any()``: bytes waiting in the RX buffer."""
        with self._cv:
            return len(self._rx)

    def receive(self, nbytes: int | None = None) -> bytes:
        """Take up to `nbytes` (None: all) waiting bytes; b"" if none."""
        with self._cv:
            n = len(self._rx) if nbytes is None else min(nbytes, len(self._rx))
            chunk = bytes(self._rx[:n])
            del self._rx[:n]
            return chunk

    def receive_line(self) -> bytes:
        """Take the waiting bytes up to and including the first ``\\n`` (all if none)."""
        with self._cv:
            end = self._rx.find(b"\n")
            n = len(self._rx) if end < 0 else end + 1
            chunk = bytes(self._rx[:n])
            del self._rx[:n]
            return chunk

    def has_line(self) -> bool:
        """True if a ``\\n`` is waiting in the RX buffer."""
        with self._cv:
            return b"\n" in self._rx

    # -- host side -------------------------------------------------------------------------------
    def attach(self, faults: Faults | None = None, *, baudrate: int | None = None,
               on_data: DataCallback | None = None) -> "UartLink":
        """Plug a host end onto the wire (the one plugged in before is unplugged).

        Args:
            faults: what goes wrong on the camera→host bytes.
            baudrate: the host UART's baud rate (None: the camera's, whatever it is).
            on_data: instead of buffering, hand every write()'s bytes (after baud garbling
                and faults) to this callable, in the camera's thread (``balloon sim``).
        """
        with self._cv:
            if self._host is not None:
                self._host._dead = True
            self._host = UartLink(self, FaultInjector(faults or Faults()), baudrate, on_data)
            self._cv.notify_all()
            return self._host

    @property
    def host(self) -> "UartLink | None":
        """The host end plugged in, if any."""
        return self._host

    def _from_host(self, data: bytes, baudrate: int | None) -> None:
        """Bytes the host end sent arrive at the camera's RX (called with the lock held)."""
        config = self._config
        if config is None:
            self.rx_disabled += len(data)
            return
        data = garble(data, baudrate or config.baudrate, config.baudrate)
        room = max(0, config.read_buf_len - len(self._rx))
        self._rx += data[:room]
        self.rx_bytes += min(room, len(data))
        self.rx_overflow += max(0, len(data) - room)
        self._cv.notify_all()

    def _unplug(self, link: "UartLink") -> None:
        if self._host is link:
            self._host = None
        link._dead = True
        link._buf.clear()
        self._cv.notify_all()


class UartLink:
    """The host end of a :class:`UartWire` (the robot's UART, or a USB-serial adapter)."""

    def __init__(self, wire: UartWire, faults: FaultInjector, baudrate: int | None,
                 on_data: DataCallback | None) -> None:
        self._wire = wire
        self._faults = faults
        self._baudrate = baudrate
        self.on_data = on_data
        self._buf = bytearray()
        self._dead = False

    @property
    def alive(self) -> bool:
        """False once closed, replaced by another host end or cut by a fault."""
        return not self._dead and self._wire._host is self

    @property
    def baudrate(self) -> int | None:
        """The host UART's baud rate (None: the camera's)."""
        return self._baudrate

    def _check_alive(self) -> None:
        if not self.alive:
            raise LinkDown("the emulated camera's UART wire is unplugged at the host end")

    def _arrive(self, data: bytes) -> bytes | None:
        """Camera→host bytes (lock held): buffered, or returned for ``on_data`` (faults
        applied)."""
        if self.on_data is not None:
            budget = self._faults.budget()
            chunk = data if budget is None else data[:budget]
            out = self._faults.apply(chunk)
            if budget is not None and len(data) >= budget:
                self._wire._unplug(self)
            return out
        room = max(0, HOST_BUFFER_LIMIT - len(self._buf))
        self._buf += data[:room]
        self._wire.host_overflow += max(0, len(data) - room)
        return None

    @property
    def in_waiting(self) -> int:
        with self._wire._cv:
            self._check_alive()
            return len(self._buf)

    def read(self, size: int, timeout: float | None) -> bytes:
        """Read up to `size` bytes, waiting at most `timeout` seconds (None: forever).

        Raises:
            LinkDown: the link is closed, replaced, or cut by ``disconnect_after``.
        """
        wire = self._wire
        with wire._cv:
            if not wire._cv.wait_for(lambda: self._buf or not self.alive, timeout):
                return b""
            self._check_alive()
            budget = self._faults.budget()
            if budget == 0:
                wire._unplug(self)
                self._check_alive()
            n = min(size, len(self._buf)) if budget is None else min(size, len(self._buf),
                                                                       budget)
            chunk = bytes(self._buf[:n])
            del self._buf[:n]
            data = self._faults.apply(chunk)
            if budget is not None and n == budget:
                wire._unplug(self)  # the cable is cut after these bytes
            return data

    def write(self, data: bytes) -> int:
        """The host transmits `data` to the camera's RX (never blocks, like a UART without
        flow control); the byte count."""
        wire = self._wire
        with wire._cv:
            self._check_alive()
            wire._from_host(bytes(data), self._baudrate)
        return len(data)

    def reset_input_buffer(self) -> None:
        with self._wire._cv:
            self._buf.clear()

    def set_baudrate(self, baudrate: int | None) -> None:
        """The host UART's new baud rate (None: follow the camera); nothing is flushed."""
        with self._wire._cv:
            self._check_alive()
            self._baudrate = baudrate

    def close(self) -> None:
        """Unplug this end: its buffer is gone, later camera bytes are lost."""
        with self._wire._cv:
            self._wire._unplug(self)


__all__ = ["DEFAULT_READ_BUF_LEN", "HOST_BUFFER_LIMIT", "UART_BUS", "UartConfig", "UartLink",
           "UartWire", "garble"]
