"""Ground truth: where the target really is, read from what labelling tools write.

* :mod:`.formats`: ground-truth files of videos (annotation tools' exports) as one per-frame
  table.
* :mod:`.boxes`: boxes files of labelled still frames, the frames themselves, and their split
  into fitting and held-out frames.

No imports here: each user imports the module it reads.
"""
