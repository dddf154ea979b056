"""The one exception tree of balloon.

Core code raises these; the CLI catches :class:`BalloonError` in one place
(`balloon_cli.cli`) and prints ``balloon: error: <message>`` on one line, with
the hint that tells the user how to fix it, then exits with :data:`EXIT_ERROR`.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_THRESHOLD = 3  # a score below --fail-under
EXIT_INTERRUPTED = 130


class Interrupted(KeyboardInterrupt):
    """Ctrl-C after a long-running command saved what it had received.

    Sampling, recording and monitoring raise it once their output is safe; the CLI reports
    :attr:`result` (the partial run), then re-raises so the funnel exits 130.
    """

    def __init__(self, result: object) -> None:
        super().__init__()
        self.result = result


class BalloonError(Exception):
    """Base of every error balloon reports to a user.

    Args:
        message: what went wrong, naming the file, key or value involved.
        hint: what to do about it (optional), appended to the one-line message.
    """

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return f"{self.message} ({self.hint})" if self.hint else self.message


class ProfileError(BalloonError):
    """A profile file is missing, unreadable or fails validation."""


class SampleError(BalloonError):
    """A sample file is missing, unreadable or holds no usable A/B pair."""


class FitError(BalloonError):
    """The colour model cannot be fitted from the given samples."""


class MissingExtra(BalloonError):
    """A feature needs an optional dependency that is not installed (the hint names the
    ``pip install 'balloon-cli[EXTRA]'`` that brings it)."""


def missing_extra(what: str, module: str, extra: str) -> MissingExtra:
    """The error for `what` (e.g. ``--plot``) needing `module` from the `extra` extra."""
    return MissingExtra(f"{what} needs {module}, which is not installed",
                        hint=f"pip install 'balloon-cli[{extra}]'")


class OutputError(BalloonError):
    """An output file cannot be written."""


class DeviceError(BalloonError):
    """The camera cannot be reached, or it answered something unexpected."""


class VideoError(BalloonError):
    """A video or image sequence cannot be read or written."""


class SceneError(BalloonError):
    """A synthetic scene name or a scene parameter is invalid."""


class TruthError(BalloonError):
    """A ground-truth file is missing, unreadable, malformed or ambiguous."""
