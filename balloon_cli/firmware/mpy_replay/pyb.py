# Fake `pyb` (MicroPython, replay harness): what the camera scripts touch, doing nothing.
class LED:
    def __init__(self, n):
        pass

    def on(self):
        pass

    def off(self):
        pass

    def toggle(self):
        pass


def delay(ms):
    pass
