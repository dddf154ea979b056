# Fake `machine` (MicroPython, replay harness): what the camera scripts touch, doing nothing.
class LED:
    def __init__(self, *args):
        pass

    def on(self):
        pass

    def off(self):
        pass

    def toggle(self):
        pass
