"""`balloon synth`: render a synthetic test clip with exact per-frame truth."""

from __future__ import annotations

import json

from typing import Literal

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from balloon_cli.cli import console
from balloon_cli.cli.app import app
from balloon_cli.errors import EXIT_USAGE
from balloon_cli.synth.scene import BACKGROUNDS, BALLOON_COLOURS, SCENES, get_scene

Background = Literal[BACKGROUNDS]           # synth.scene.BACKGROUNDS
Colour = Literal[BALLOON_COLOURS]           # synth.scene.BALLOON_COLOURS
SceneName = Literal[tuple(SCENES)]          # the named scenes


def _names(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    return tuple(part.strip() for part in text.split(",") if part.strip())


def _list_scenes() -> None:
    table = Table(title="synthetic scenes (balloon synth --scene NAME)", title_justify="left")
    table.add_column("scene", style="bold")
    table.add_column("seed", justify="right")
    table.add_column("contents")
    for scene in SCENES.values():
        table.add_row(scene.name, str(scene.seed), scene.description)
    console.out.print(table)


@app.command()
def synth(
    output: str = typer.Option(None, "-o", "--output",
                               help="clip.mp4, or DIR/ (ends in / or exists) for PNG frames "
                                    "frame_0000.png, ..."),
    truth: str = typer.Option(None, "--truth",
                              help="Truth CSV [default: beside the output, clip.mp4 -> "
                                   "clip.csv, DIR/ -> DIR.csv]."),
    scene_name: SceneName = typer.Option("clean", "--scene",
                                         help="Named scene (see --list-scenes)."),
    list_scenes: bool = typer.Option(False, "--list-scenes", help="List the named scenes "
                                                                  "and exit."),
    seed: int = typer.Option(None, "--seed", min=0, help="Random seed [default: the scene's]."),
    frames: int = typer.Option(300, "--frames", min=1, help="Number of frames."),
    size: str = typer.Option(None, "--size", help="QVGA (320x240, default) or HQVGA (240x160)."),
    fps: float = typer.Option(None, "--fps", help="Frames per second [default: 25]."),
    background: Background = typer.Option(None, "--background", help="The backdrop."),
    clutter: float = typer.Option(None, "--clutter", help="Background clutter, 0..2."),
    colour: Colour = typer.Option(None, "--colour", help="Target colour."),
    target_size: float = typer.Option(None, "--target-size",
                                      help="Target radius as a share of the frame height."),
    motion: float = typer.Option(None, "--motion", help="Wandering amplitude, 0 (still)..2."),
    fast_moves: float = typer.Option(None, "--fast-moves",
                                     help="Fast dashes per 100 frames (0 = off)."),
    exits: float = typer.Option(None, "--exits",
                                help="Share of dashes that leave the frame, 0..1."),
    spin: float = typer.Option(None, "--spin", help="Spin, revolutions per second."),
    occluders: float = typer.Option(None, "--occluders",
                                    help="Occluder passes per 100 frames (0 = off)."),
    occluder_kinds: str = typer.Option(None, "--occluder-kinds",
                                       help="Comma list of hand, pole, board, balloon."),
    occluder_size: float = typer.Option(None, "--occluder-size",
                                        help="Occluder size relative to the target "
                                             "(> ~1.3 can hide it fully)."),
    distractors: int = typer.Option(None, "--distractors",
                                    help="Balloons of other colours (0 = off)."),
    distractor_colours: str = typer.Option(None, "--distractor-colours",
                                           help="Comma list, e.g. purple,red."),
    crossings: float = typer.Option(None, "--crossings",
                                    help="Same-colour balloons crossing the target's path, "
                                         "per 100 frames (0 = off)."),
    green_cast: float = typer.Option(None, "--green-cast",
                                     help="Sensor green cast on white/grey, 0 (off)..0.5."),
    exposure_drift: float = typer.Option(None, "--exposure-drift",
                                         help="Slow brightness drift amplitude, 0 (off)..0.5."),
    noise: float = typer.Option(None, "--noise", help="Sensor noise sigma, 8-bit counts "
                                                      "(0 = off)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing clip or truth "
                                                      "file."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Render a synthetic clip of a foil balloon with exact per-frame truth.

    Same scene and seed give the same frames, bit for bit. Ingredient options override
    the named scene's values; 0 turns an ingredient off.

    \b
    Truth CSV columns, one row per frame:
      frame              0-based frame index
      x,y,w,h            box of the target's visible pixels (0,0,0,0 when hidden)
      visible            1 if any of the target is visible; 0 if fully occluded
                         or out of frame
      cx,cy              centre of the whole balloon in pixels (even when hidden)
      occluded_fraction  share of the balloon hidden by occluders or the frame
                         edge, 0..1
    """
    if list_scenes:
        _list_scenes()
        return
    if not output:
        console.error("missing option '-o' / '--output' (a .mp4 file or a DIR/ for PNG "
                       "frames)")
        raise typer.Exit(EXIT_USAGE)
    from balloon_cli.fsio import check_outputs
    from balloon_cli.synth.clip import default_truth_path, is_sequence_path

    frames_dir = is_sequence_path(output)
    check_outputs({"-o": output, "--truth": truth or default_truth_path(output)}, force=force,
                  directories=("-o",) if frames_dir else ())
    scene = get_scene(
        scene_name, seed=seed, size=size.upper() if size else None, fps=fps,
        background=background, clutter=clutter, target_colour=colour, target_size=target_size,
        motion=motion, fast_moves=fast_moves, exits=exits, spin=spin, occluders=occluders,
        occluder_kinds=_names(occluder_kinds), occluder_size=occluder_size,
        distractors=distractors, distractor_colours=_names(distractor_colours),
        crossings=crossings, green_cast=green_cast, exposure_drift=exposure_drift, noise=noise)
    with Progress(TextColumn("synth {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeRemainingColumn(), console=console.err, transient=True,
                  disable=as_json or not console.err.is_terminal) as bar:
        task = bar.add_task(scene.name, total=frames)
        from balloon_cli.synth.clip import write_clip  # numpy, OpenCV: only when rendering

        report = write_clip(output, truth, scene, frames,
                            progress=lambda done, total: bar.update(task, completed=done))
    data = report.to_dict()
    if as_json:
        console.out.print_json(json.dumps(data))
        return
    w, h = report.resolution_wh
    table = Table(title=f"synthetic clip → {data['output']}", show_header=False,
                  title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    table.add_row("scene", f"{scene.name} (seed {scene.seed})")
    table.add_row("frames", f"{report.frames} × {w}×{h} at {scene.fps:g} fps ({report.kind})")
    table.add_row("truth", data["truth"])
    table.add_row("target", f"visible in {report.visible_frames} frames, partly hidden in "
                            f"{report.occluded_frames}, fully hidden in {report.hidden_frames}")
    table.add_row("time", f"{report.seconds:.2f} s ({report.ms_per_frame:.1f} ms/frame)")
    console.out.print(table)
