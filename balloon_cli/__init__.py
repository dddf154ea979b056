"""balloon: calibrate, deploy and score a colour-balloon tracker for the Arduino Nicla Vision."""


def __getattr__(name: str):
    # The version is read from the installed metadata on first use only: importlib.metadata
    # scans the environment (~30 ms), which `balloon --help` need not pay.
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("balloon-cli")
        except PackageNotFoundError:  # running from a source tree that was never installed
            value = "0+unknown"
        globals()["__version__"] = value
        return value
    raise AttributeError(name)
