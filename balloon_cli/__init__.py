"""balloon: calibrate, deploy and score a colour-balloon tracker for the Arduino Nicla Vision."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("balloon")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
