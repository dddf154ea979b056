"""Runs MicroPython source with CPython inside a sandbox namespace of fake OpenMV modules.

One :class:`Runtime` is one MicroPython VM lifetime: a soft reset makes a new one (fresh globals,
fresh modules), while the hardware (sensor registers, clock, LEDs) lives on in ``Hardware``.
"""

from __future__ import annotations

import builtins
import errno
import posixpath
import sys
import types
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .signals import HardReset, PowerOff

if TYPE_CHECKING:
    from .repl import Firmware

OK, EXCEPTION, SYSTEM_EXIT = "ok", "exception", "system_exit"

_MESSAGES = {  # CPython wording → MicroPython wording for the common cases
    "division by zero": "divide by zero",
    "integer division or modulo by zero": "divide by zero",
    "float division by zero": "divide by zero",
}


@dataclass
class Result:
    """Outcome of running one chunk of source."""

    status: str
    traceback: str = ""


class DeviceStdout:
    """``sys.stdout`` on the device: UTF-8, cooked (``\\n`` → ``\\r\\n``) into the USB link."""

    def __init__(self, firmware: "Firmware") -> None:
        self._firmware = firmware

    def write(self, text: str) -> int:
        if isinstance(text, (bytes, bytearray)):
            data = bytes(text)
        else:
            data = str(text).encode("utf-8")
        self._firmware.board.write(data.replace(b"\n", b"\r\n"))
        return len(text)

    def flush(self) -> None:
        pass


class Runtime:
    """A MicroPython VM: globals, ``sys.modules``, cwd, and the interrupt tracer."""

    def __init__(self, firmware: "Firmware", *, line_checks: bool = True) -> None:
        """``line_checks=False``: no per-line check for a Ctrl-C or a reset from the host
        (a headless run has no host; the tracer costs a fifth of the run)."""
        from .modules import make_builtin_modules

        self.line_checks = line_checks
        self.firmware = firmware
        self.board = firmware.board
        self.hardware = firmware.hardware
        self.fs = firmware.board.fs
        self.cwd = "/flash"
        self.stdout = DeviceStdout(firmware)
        self.user_files: set[str] = {"<stdin>", "boot.py", "main.py"}
        self.builtins = self._make_builtins()
        self.modules: dict[str, types.ModuleType] = {}
        self._factories = make_builtin_modules()
        self.globals: dict[str, Any] = {"__name__": "__main__", "__builtins__": self.builtins}

    # -- execution -----------------------------------------------------------------------------
    def compile(self, source: str | bytes, filename: str, mode: str = "exec"):
        if isinstance(source, (bytes, bytearray)):
            source = bytes(source).decode("utf-8", "replace")
        self.user_files.add(filename)
        return compile(source, filename, mode, dont_inherit=True)

    def run(self, source: str | bytes, filename: str = "<stdin>", *, single: bool = False) -> Result:
        """Compile and run; exceptions become a MicroPython-style traceback in the result.

        ``single`` is the friendly REPL's mode: an expression's value is printed with repr().
        """
        try:
            code = None
            if single:
                try:
                    code = self.compile(source, filename, "eval")
                except SyntaxError:
                    code = None
            if code is not None:
                value = self._exec(code, want_value=True)
                if value is not None:
                    self.stdout.write(repr(value) + "\n")
                    self.globals["_"] = value
            else:
                self._exec(self.compile(source, filename, "exec"))
            return Result(OK)
        except (HardReset, PowerOff):
            raise
        except SystemExit:
            return Result(SYSTEM_EXIT)
        except BaseException as exc:  # noqa: BLE001 - the device reports every exception
            return Result(EXCEPTION, self.format_exception(exc))

    def _exec(self, code, want_value: bool = False):
        previous = sys.gettrace()
        sys.settrace(self._trace if self.line_checks else None)
        try:
            with self.board.interrupt_armed():
                self.board.check()
                if want_value:
                    return eval(code, self.globals)  # noqa: S307 - this is the emulated VM
                exec(code, self.globals)  # noqa: S102
                return None
        finally:
            sys.settrace(previous)

    def _trace(self, frame, event, arg):
        if frame.f_code.co_filename in self.user_files:
            self.board.check()
            return self._trace_line
        return None

    def _trace_line(self, frame, event, arg):
        if event == "line":
            self.board.check()
        return self._trace_line

    # -- tracebacks ------------------------------------------------------------------------------
    def format_exception(self, exc: BaseException) -> str:
        lines = ["Traceback (most recent call last):"]
        if isinstance(exc, SyntaxError) and exc.filename in self.user_files:
            lines.append(f'  File "{exc.filename}", line {exc.lineno or 1}')
        tb = exc.__traceback__
        while tb is not None:
            code = tb.tb_frame.f_code
            if code.co_filename in self.user_files:
                lines.append(f'  File "{code.co_filename}", line {tb.tb_lineno}, in {code.co_name}')
            tb = tb.tb_next
        lines.append(exception_line(exc))
        return "\n".join(lines) + "\n"

    # -- the sandbox ---------------------------------------------------------------------------
    def _make_builtins(self) -> dict[str, Any]:
        names = dict(vars(builtins))
        for name in ("breakpoint", "copyright", "credits", "license", "exit", "quit", "help"):
            names.pop(name, None)
        names["print"] = self._print
        names["open"] = self.open
        names["__import__"] = self._import
        names["input"] = self._input
        return names

    def _print(self, *args, sep=" ", end="\n", file=None) -> None:
        out = self.stdout if file is None else file
        out.write(sep.join(str(a) for a in args) + end)

    def _input(self, prompt: str = "") -> str:
        self.stdout.write(prompt)
        chars = []
        while True:
            byte = self.board.getc()
            if byte in (0x0D, 0x0A):
                self.stdout.write("\n")
                return bytes(chars).decode("utf-8", "replace")
            chars.append(byte)

    def abspath(self, path: str) -> str:
        return self.fs.abspath(self.cwd, path)

    def open(self, path, mode: str = "r", *args, **kwargs):
        return self.fs.open(self.abspath(path), mode)

    def _import(self, name, globals=None, locals=None, fromlist=(), level=0):
        if level:
            raise ImportError("can't perform relative import")
        head = name.split(".")[0]
        module = self.load_module(head)
        if "." in name:
            for part in name.split(".")[1:]:
                module = getattr(module, part)
            return module if fromlist else self.load_module(head)
        return module

    def load_module(self, name: str) -> types.ModuleType:
        if name in self.modules:
            return self.modules[name]
        factory = self._factories.get(name)
        if factory is not None:
            module = factory(self)
        else:
            module = self._load_flash_module(name)
        self.modules[name] = module
        return module

    def _load_flash_module(self, name: str) -> types.ModuleType:
        for directory in (self.cwd, "/flash", "/flash/lib"):
            path = posixpath.join(directory, name + ".py")
            if self.fs.exists(path) and not self.fs.exists(path + "/"):
                try:
                    source = self.fs.read_bytes(path)
                except OSError:
                    continue
                module = types.ModuleType(name)
                module.__dict__["__builtins__"] = self.builtins
                module.__file__ = path
                filename = path[len("/flash/"):] if path.startswith("/flash/") else path
                self.modules[name] = module
                try:
                    exec(self.compile(source, filename), module.__dict__)  # noqa: S102
                except BaseException:
                    self.modules.pop(name, None)
                    raise
                return module
        raise ImportError(f"no module named '{name}'")


def exception_line(exc: BaseException) -> str:
    """The last traceback line as MicroPython prints it, e.g. ``OSError: [Errno 2] ENOENT``."""
    name = "OSError" if isinstance(exc, OSError) else type(exc).__name__
    args = exc.args
    if isinstance(exc, OSError) and args and isinstance(args[0], int):
        return f"{name}: [Errno {args[0]}] {errno.errorcode.get(args[0], args[0])}"
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg or 'invalid syntax'}"
    if not args:
        return f"{name}: "
    if len(args) == 1:
        text = str(args[0])
        if isinstance(exc, NameError) and text.endswith(" is not defined"):
            text = text.replace(" is not defined", " isn't defined")
        return f"{name}: {_MESSAGES.get(text, text)}"
    return f"{name}: {args!r}"
