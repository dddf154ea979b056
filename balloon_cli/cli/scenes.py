"""The per-scene table that `eval FRAMES --truth boxes.csv` and `fit --check-scenes` print."""

from __future__ import annotations

from typing import Any

from rich.markup import escape
from rich.table import Table

from balloon_cli.cli import console


def print_scenes(report: Any, title: str) -> None:
    """A :class:`balloon_cli.scoring.scenes.SceneReport` as a table (one row a scene and
    the scenes together), then its hit rate."""
    label = report.label
    t = Table(title=escape(title), title_justify="left")
    for col in ("scene", "frames", f"with {label}", "hits", "false locks", "misses"):
        t.add_column(col, justify="left" if col == "scene" else "right")
    for s in report.scenes:
        t.add_row(s.scene, str(s.held.frames), str(s.targets), str(s.held.hits),
                  str(s.held.false_locks), str(s.held.misses))
    t.add_row("all scenes", str(report.frames), str(report.targets), str(report.hits),
              str(report.false_locks), str(report.misses), style="bold")
    console.out.print(t)
    console.out.print(f"hit rate {report.hit_rate:.1%} of the frames with a {label} balloon")
