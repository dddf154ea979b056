"""The Typer application and the one error funnel of the CLI.

Command modules register on :data:`app`. Errors from the core reach
:meth:`_FunnelGroup.invoke`, the one place where a
:class:`~balloon_cli.errors.BalloonError` becomes a one-line message on stderr
and a documented exit code (README "Exit codes").
"""

from __future__ import annotations

import logging

import typer
from typer.core import TyperGroup

import balloon_cli
from balloon_cli.cli import console
from balloon_cli.errors import EXIT_ERROR, EXIT_INTERRUPTED, BalloonError


#: ``balloon --help`` lists the commands in the order of the workflow, then the rest.
WORKFLOW = ("gains", "sample", "fit", "flash", "eval", "monitor", "view", "record", "tune", "sim",
            "synth", "ports", "emulate", "profile", "doctor")


class _FunnelGroup(TyperGroup):
    """Turns library errors and Ctrl-C into one line and an exit code; lists the commands
    in workflow order."""

    def list_commands(self, ctx):  # type: ignore[override]
        names = super().list_commands(ctx)
        rank = {n: i for i, n in enumerate(WORKFLOW)}
        return sorted(names, key=lambda n: (rank.get(n, len(WORKFLOW)), n))

    def invoke(self, ctx):  # type: ignore[override]
        try:
            return super().invoke(ctx)
        except BalloonError as exc:
            console.error(str(exc))
            raise typer.Exit(EXIT_ERROR) from None
        except KeyboardInterrupt:
            console.error("interrupted")
            raise typer.Exit(EXIT_INTERRUPTED) from None


app = typer.Typer(
    cls=_FunnelGroup,
    name="balloon",
    help="Calibrate, deploy and score a colour-balloon tracker for the Arduino Nicla Vision.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


class _ConsoleLog(logging.Handler):
    """The library's log records (it never prints) as ``balloon: ...`` lines on stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        console.err.print(f"balloon: {record.getMessage()}", markup=False, highlight=False,
                          soft_wrap=True)


_HANDLER = _ConsoleLog()


def _set_verbosity(level: int) -> None:
    logger = logging.getLogger("balloon_cli")
    logger.removeHandler(_HANDLER)
    if level <= 0:
        logger.setLevel(logging.WARNING)
        return
    logger.setLevel(logging.INFO if level == 1 else logging.DEBUG)
    logger.addHandler(_HANDLER)
    logger.propagate = False


def _version(value: bool) -> None:
    if value:
        typer.echo(f"balloon {balloon_cli.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    ctx: typer.Context,
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Show the version and exit."),
    trace: str = typer.Option(None, "--trace", metavar="FILE",
                              help="Log every byte on the serial link (hex and text) to FILE, "
                                   "or to stderr with -."),
    verbose: int = typer.Option(0, "--verbose", "-v", count=True,
                                help="Say where values came from (port, profile file, "
                                     "kernels, ...) on stderr; -vv for more."),
) -> None:
    """Calibrate, deploy and score a colour-balloon tracker for the Arduino Nicla Vision."""
    from balloon_cli.device.trace import set_trace

    _set_verbosity(verbose)
    if trace is None:
        set_trace(None)
        return
    if trace == "-":
        set_trace(lambda line: console.err.print(line, markup=False, highlight=False))
        ctx.call_on_close(lambda: set_trace(None))
        return
    try:
        handle = open(trace, "a", encoding="utf-8")  # closed when the command ends
    except OSError as exc:
        raise BalloonError(f"--trace {trace}: cannot write it: {exc.strerror or exc}") from None

    def sink(line: str) -> None:
        handle.write(line + "\n")
        handle.flush()

    def finish() -> None:
        set_trace(None)
        handle.close()
    set_trace(sink)
    ctx.call_on_close(finish)
