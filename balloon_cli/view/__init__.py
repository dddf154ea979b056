"""`balloon view`: the camera's frames live in a local web page, with the detector's overlays,
and teaching by dragging (samples from a rectangle, fit). See :mod:`.session` (state and
actions) and :mod:`.server` (HTTP)."""
