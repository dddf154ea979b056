"""What runs on the camera: its MicroPython scripts, rendered, put on the board, and read back.

* :mod:`.templates`: renders the scripts of ``firmware_templates/`` (Jinja) and validates them
  as the camera's MicroPython.
* :mod:`.mainpy`: the detector's ``main.py``, rendered from a profile.
* :mod:`.flash`: `balloon flash`: put ``main.py`` on the camera and prove that it runs.
* :mod:`.monitor`: `balloon monitor`: read the detector's per-frame lines from the camera.
* :mod:`.gains`: `balloon gains`: read the sensor's settled gains and exposure into a profile.
* :mod:`.sample`: `balloon sample`: stream LAB A/B cell means from the camera into a CSV.
* :mod:`.record`: `balloon record`: stream the camera's own frames into a video or images.
* :mod:`.sim`: `balloon sim`: run a camera script on video frames in the emulator.

No imports here: each command imports only the module it needs.
"""
