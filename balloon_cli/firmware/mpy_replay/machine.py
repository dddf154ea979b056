# Fake `machine` (MicroPython, replay harness): what the camera scripts touch, doing nothing.
from pyb import LED  # noqa: F401  (the same do-nothing LED)
