"""Decision code in a MicroPython-safe subset, shared by `balloon eval` and the camera.

Every file here is imported on the host AND inlined into the rendered ``main.py``
(see :func:`balloon_cli.pipeline.inline.portable_source`). The subset: plain
functions and small classes, floats/ints/lists/tuples/dicts, ``import math`` and
``from .sibling import name`` (dropped when inlining) and nothing else. It is
enforced by ``tests/pipeline/test_portable_subset.py`` (``ast`` + ``mpy-cross``).

Parameters arrive as one plain dict (:func:`balloon_cli.pipeline.params_from_profile`);
``params["legacy"]`` True reproduces the seed's quirks exactly.
"""
