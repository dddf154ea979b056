"""`balloon sample --cells X,Y,W,H`: the camera's grid cells inside a pixel rectangle, every
frame, into a sample CSV (what a drag on the `balloon view` page does for one frame)."""

from __future__ import annotations

import json
from pathlib import Path

from balloon_cli import profile as profiles
from balloon_cli.cli import console


def sample_cells(cells: str, *, output: Path | None, profile: str | None, port: str | None,
                 frames: int, duration: float, append: bool, force: bool,
                 as_json: bool) -> None:
    """The body of ``balloon sample --cells``: parse, run, report."""
    from balloon_cli.device import open_transport
    from balloon_cli.errors import Interrupted, SampleError
    from balloon_cli.firmware.cells import Rect, open_recorder, run_cell_sampling

    rect = Rect.parse(cells)
    base = profiles.load_named(profile) if profile else profiles.Profile.new("default")
    path = output or Path("samples-cells.csv")
    if path.is_dir():
        raise SampleError(f"-o {path} is a directory", hint="pass a CSV file name")
    if append and force:
        raise SampleError("--append and --force contradict each other",
                          hint="--append adds to the CSV, --force replaces it: pick one")
    recorder = open_recorder(path, append=append, overwrite=force)
    interrupted = None
    try:
        with open_transport(port) as transport, \
                console.err.status(f"sampling the cells inside {rect.text()}…"):
            try:
                run = run_cell_sampling(transport, base, rect, recorder, frames=frames,
                                        duration_s=duration)
            except Interrupted as exc:
                run, interrupted = exc.result, exc
    except BaseException:
        if not recorder.closed:
            recorder.discard()
        raise
    summary = {"path": str(run.path) if run.path else None, "frames": run.frames,
               "rows": run.rows, "garbled": run.garbled, "stopped": run.stopped,
               "cells": rect.text()}
    if as_json:
        console.out.print_json(json.dumps(summary))
    else:
        saved = f"{run.rows} samples from {run.frames} frames saved to {run.path}" \
            if run.path else "no frame arrived; nothing saved"
        garbled = f"; {run.garbled} garbled lines skipped" if run.garbled else ""
        console.out.print(f"{saved}{garbled}", markup=False)
    if run.error is not None:
        raise run.error
    if interrupted is not None:
        raise interrupted
