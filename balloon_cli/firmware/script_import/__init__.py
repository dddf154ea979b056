"""`balloon profile import`: a legacy profile from the seed's OpenMV script, read and never run.

Teams that run the original tracker keep their tuned constants inside its ``detection.py``.
:func:`import_script` parses such a script with :mod:`ast` (literals only: no ``eval``, no
import, nothing of the script runs) and builds a profile with ``legacy = true`` with which
``balloon eval`` reproduces the script frame for frame:

* module-level constants (``SENSITIVITY = 2.7``, ``CONFIDENCE_THRESHOLD = 0.35 * (1.0 /
  SENSITIVITY)``, ``DECAY``, ``DT``, ``Q``, ``R``, ``VEL_ALPHA``, ``VEL_DECAY``,
  ``POS_SMOOTH_ALPHA``, ``MAX_COV_TRACE``, ``R_GAIN``...), evaluated by a small constant
  evaluator (numbers, strings, ``+ - * / // % **``, unary minus, tuples and lists, and names
  assigned earlier to such values);
* inside the detection function (``run_detection()``): ``GAUSSIAN_INFO`` (the string
  ``"[mu_a, mu_b] , [[p00, p01], [p10, p11]]"``, each part read with
  :func:`ast.literal_eval`) and ``N_ROWS, N_COLS = 12, 18``;
* call arguments and comparisons of the detection code: ``mask.close(2)``, ``mask.open(2)``,
  ``mask.find_blobs(..., pixels_threshold=50, area_threshold=50, merge=True)``,
  ``0.5 <= blob.w() / blob.h() <= 2.0``, ``blob.solidity() >= 0.4``,
  ``blob.elongation() <= 2.0``, ``if dist < 20: score *= 1.8`` and the lock boost
  ``min(c + 1.0, 1.0)``;
* the camera set-up: ``sensor.set_framesize(sensor.HQVGA)`` (through a name or a parameter
  default too) and ``sensor.ioctl(sensor.IOCTL_SET_FOV_WIDE, True)``.

Nothing is guessed: a value the evaluator cannot know (``SENSITIVITY = read_config()``, or an
expression that depends on one) is listed in :attr:`ImportResult.unresolved` and its profile
key keeps the seed's default, as does every key the script does not define
(:attr:`ImportResult.missing`).

Modules: :mod:`.source` (read and parse), :mod:`.consteval` (the constant evaluator),
:mod:`.scopes` and :mod:`.reader` (the script's names and detection code), :mod:`.colour`,
:mod:`.detection` and :mod:`.camera` (what is read), :mod:`.build` (the profile and result).

Example:
    >>> r = import_script("detection.py")                    # doctest: +SKIP
    >>> r.found["detector.sensitivity"]                      # doctest: +SKIP
    (2.7, 'line 10')
    >>> profiles.dump(r.profile, "profiles/detection.toml")  # doctest: +SKIP
"""

from balloon_cli.firmware.script_import.build import ImportResult, import_script
from balloon_cli.firmware.script_import.source import ScriptImportError

__all__ = ["ImportResult", "ScriptImportError", "import_script"]
