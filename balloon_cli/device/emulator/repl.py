"""The emulated firmware: boot order and the byte-exact MicroPython REPLs of ``pyexec.c``.

Runs in the board's thread; ``board.getc()`` blocks for the next host byte and
``board.write()`` sends bytes to the host. Friendly and raw REPL, raw-paste with its 128-byte
window, paste mode, soft reset (``MPY: soft reboot``) and the v4.x rule that ``main.py`` runs
only after power-on or a hard reset.
"""

from __future__ import annotations

import codeop
import struct
from typing import TYPE_CHECKING

from .hardware import Hardware
from .runtime import EXCEPTION, SYSTEM_EXIT, Runtime
from .signals import MICROPYTHON_VERSION, OPENMV_VERSION, HardReset, PowerOff

if TYPE_CHECKING:
    from .board import Emulator

BOARD_MACHINE = "Arduino Nicla Vision with STM32H747"
BANNER = (f"OpenMV v{'.'.join(map(str, OPENMV_VERSION))}; MicroPython v{MICROPYTHON_VERSION}; "
          f"{BOARD_MACHINE}")
RAW_BANNER = b"raw REPL; CTRL-B to exit\r\n"
RAW_PASTE_WINDOW = 128  # MICROPY_REPL_STDIN_BUFFER_MAX (256) / 2

FRIENDLY, RAW = "friendly", "raw"
CTRL_A, CTRL_B, CTRL_C, CTRL_D, CTRL_E = 0x01, 0x02, 0x03, 0x04, 0x05
FORCED_EXIT = "forced_exit"


class Firmware:
    """The OpenMV 4.x main loop (``ports/stm32/main.c``) for one :class:`Emulator`."""

    def __init__(self, board: "Emulator") -> None:
        self.board = board
        self.hardware: Hardware | None = None
        self.runtime: Runtime | None = None
        self.mode = FRIENDLY

    # -- boot -------------------------------------------------------------------------------
    def run(self) -> None:
        """Thread body: power-on, then soft resets, until powered off; hard resets loop here."""
        try:
            while True:
                self.hardware = Hardware(self.board)
                self.board.boots += 1
                self.board.hardware = self.hardware
                self.mode = FRIENDLY
                try:
                    self._power_cycle()
                except HardReset:
                    self.board.usb_reenumerate()
        except PowerOff:
            pass

    def _power_cycle(self) -> None:
        first_soft_reset = True
        while True:
            self._soft_boot(first_soft_reset)
            first_soft_reset = False
            # soft_reset_exit: the VM is torn down and started again
            self.board.write(b"MPY: soft reboot\r\n")

    def _soft_boot(self, first_soft_reset: bool) -> None:
        self.board.uart.reset_peripheral()  # uart_deinit_all(): the UART wire itself stays
        self.runtime = Runtime(self)
        if self.board.fs.exists("/flash/boot.py"):
            self._run_file("boot.py")
        if first_soft_reset and self.board.fs.exists("/flash/main.py"):
            self._run_file("main.py")
            return  # v4.x: when main.py ends or is interrupted, soft-reboot into the REPL
        while True:
            if self.mode == RAW:
                outcome = self._raw_repl()
            else:
                outcome = self._friendly_repl()
            if outcome == FORCED_EXIT:
                return

    def _run_file(self, name: str) -> None:
        try:
            source = self.board.fs.read_bytes(f"/flash/{name}")
        except OSError:
            return
        result = self.runtime.run(source, name)
        if result.status == EXCEPTION:
            self._print(result.traceback)

    def _print(self, text: str) -> None:
        self.board.write(text.encode("utf-8").replace(b"\n", b"\r\n"))

    # -- raw REPL ---------------------------------------------------------------------------
    def _raw_repl(self) -> str | None:
        write, getc = self.board.write, self.board.getc
        write(RAW_BANNER)
        line = bytearray()
        write(b">")
        while True:
            c = getc()
            if c == CTRL_A:
                if len(line) == 2 and line[0] == CTRL_E:
                    # ctrl-E 'A' ctrl-A: request raw-paste mode
                    outcome = self._raw_paste(line[1])
                    if outcome == FORCED_EXIT:
                        return outcome
                    line.clear()
                    write(b">")
                    continue
                return None  # ctrl-A: reset the raw REPL (banner again)
            if c == CTRL_B:
                write(b"\r\n")  # ctrl-B: back to the friendly REPL
                self.mode = FRIENDLY
                return None
            if c == CTRL_C:
                line.clear()  # ctrl-C: clear the line
                continue
            if c != CTRL_D:
                line.append(c)
                continue
            # ctrl-D: end of input
            write(b"OK")
            if not line:
                write(b"\r\n")  # ctrl-D on an empty line: soft reset
                return FORCED_EXIT
            outcome = self._execute_framed(bytes(line))
            if outcome == FORCED_EXIT:
                return outcome
            line.clear()
            write(b">")

    def _raw_paste(self, command: int) -> str | None:
        write, getc = self.board.write, self.board.getc
        if command != ord("A") or not self.board.raw_paste:
            write(b"R\x00")  # understood, but not supported
            return None
        write(b"R\x01")  # raw-paste accepted
        window = RAW_PASTE_WINDOW
        write(struct.pack("<H", window) + b"\x01")  # window size, then "one more window free"
        source = bytearray()
        remain = window
        interrupted = False
        while True:
            c = getc()
            if c in (CTRL_C, CTRL_D):
                write(b"\x04")  # end of data acknowledged
                interrupted = c == CTRL_C
                break
            remain -= 1
            if remain == 0:
                write(b"\x01")  # another window is free
                remain = window
            source.append(c)
        if interrupted:
            write(b"\x04")
            self._print("KeyboardInterrupt: \n")
            write(b"\x04")
            return None
        return self._execute_framed(bytes(source))

    def _execute_framed(self, source: bytes) -> str | None:
        """Run code and frame its output: ``stdout \\x04 traceback \\x04``."""
        result = self.runtime.run(source, "<stdin>")
        self.board.write(b"\x04")
        if result.status == EXCEPTION:
            self._print(result.traceback)
        self.board.write(b"\x04")
        if result.status == SYSTEM_EXIT:
            return FORCED_EXIT
        return None

    # -- friendly REPL ------------------------------------------------------------------------
    def _friendly_repl(self) -> str | None:
        self._print(BANNER + "\n" + 'Type "help()" for more information.\n')
        while True:
            line = self._readline(">>> ")
            if line == CTRL_A:
                self.board.write(b"\r\n")
                self.mode = RAW
                return None
            if line == CTRL_B:
                self.board.write(b"\r\n")
                return None  # prints the banner again
            if line == CTRL_C:
                self.board.write(b"\r\n")
                continue
            if line == CTRL_D:
                self.board.write(b"\r\n")
                return FORCED_EXIT
            if line == CTRL_E:
                source = self._paste_mode()
                if source is None:
                    continue
            else:
                source = self._continue_lines(line)
                if source is None:
                    continue
            if not source.strip():
                continue
            result = self.runtime.run(source, "<stdin>", single=True)
            if result.status == EXCEPTION:
                self._print(result.traceback)
            elif result.status == SYSTEM_EXIT:
                return FORCED_EXIT

    def _continue_lines(self, first: str) -> str | None:
        lines = [first]
        while _needs_more(lines):
            more = self._readline("... ")
            if more == CTRL_C:
                self.board.write(b"\r\n")
                return None
            if more == CTRL_D or more == "" or isinstance(more, int):
                break
            lines.append(more)
        return "\n".join(lines) + "\n"

    def _paste_mode(self) -> str | None:
        write, getc = self.board.write, self.board.getc
        write(b"\r\npaste mode; Ctrl-C to cancel, Ctrl-D to finish\r\n=== ")
        buf = bytearray()
        while True:
            c = getc()
            if c == CTRL_C:
                write(b"\r\n")
                return None
            if c == CTRL_D:
                write(b"\r\n")
                return buf.decode("utf-8", "replace")
            buf.append(c)
            write(b"\r\n=== " if c == 0x0D else bytes([c]))
            if c == 0x0D:
                buf[-1] = 0x0A

    def _readline(self, prompt: str):
        """Read one line with echo; returns the text or a control code at the line's start."""
        write, getc = self.board.write, self.board.getc
        write(prompt.encode())
        line = bytearray()
        while True:
            c = getc()
            if not line and c in (CTRL_A, CTRL_B, CTRL_D, CTRL_E):
                return c
            if c == CTRL_C:
                return CTRL_C
            if c == 0x0D:
                write(b"\r\n")
                return line.decode("utf-8", "replace")
            if c in (0x08, 0x7F):
                if line:
                    del line[-1]
                    write(b"\x08 \x08")
            elif c == 0x1B:
                if getc() == ord("["):
                    getc()  # an arrow key or similar: ignored
            elif c >= 0x20:
                line.append(c)
                write(bytes([c]))


def _needs_more(lines: list[str]) -> bool:
    source = "\n".join(lines)
    if lines[-1].rstrip().endswith(":") or (len(lines) > 1 and lines[-1].strip()):
        return True
    try:
        return codeop.compile_command(source, "<stdin>", "exec") is None
    except (SyntaxError, ValueError, OverflowError):
        return False
