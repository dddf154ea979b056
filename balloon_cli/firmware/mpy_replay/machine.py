# Fake `machine` (MicroPython, replay harness): what the camera scripts touch, doing nothing
# but record UART writes; pyb.UART is machine.UART, as on the STM32 port.
from pyb import LED, UART  # noqa: F401  (the same do-nothing LED, the same UART)
