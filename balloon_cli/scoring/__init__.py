"""Scoring the detector against ground truth, and tuning it on the scores.

* :mod:`.metrics`: the scores of a single-target track against ground truth (pure numpy).
* :mod:`.eval`: `balloon eval`: run the offline detector over a clip and score it.
* :mod:`.stills`: scoring a profile on labelled still frames, one frame at a time.
* :mod:`.tune`: `balloon tune`: search detector and colour parameters on labelled frames.
* :mod:`.baseline`: the committed scores of the synth suite, and the check against them
  (``python -m balloon_cli.scoring.baseline``).
* :mod:`.plots`: score figures as PNG bytes (matplotlib).

No imports here: the detector and OpenCV load only where a module needs them.
"""
