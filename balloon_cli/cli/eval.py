"""`balloon eval`: run the offline detector over a video or image sequence, and score it
against a ground-truth file."""

from __future__ import annotations

import glob
import json
import math
from pathlib import Path
from typing import Literal, TYPE_CHECKING

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from balloon_cli.cli import console
from balloon_cli.cli.app import app
from balloon_cli.cli.scenes import print_scenes
from balloon_cli.errors import EXIT_THRESHOLD, EXIT_USAGE, BalloonError
from balloon_cli.scoring.metric_names import FAIL_UNDER_METRICS

if TYPE_CHECKING:
    from balloon_cli.scoring.eval import EvalReport
    from balloon_cli.scoring.metrics import Scores

COMPARE_CHOICES = ("legacy",)

Compare = Literal["legacy"]


def _fmt(v: float | None, unit: str = " px") -> str:
    return "–" if v is None else f"{v:.2f}{unit}"


def _share(v: float | None) -> str:
    return "–" if v is None else f"{v:.3f}"


def _summary_rows(report: EvalReport) -> list[tuple[str, str]]:
    n = max(report.frames, 1)
    at = ""
    if report.resized:  # the rule is the detector's: near_radius is in its pixels
        at = f" at {report.resolution_wh[0]}x{report.resolution_wh[1]}"
    return [
        ("detected", f"{report.frames_detected}  ({100 * report.frames_detected / n:.1f}%)"),
        ("tracking", f"{report.frames_tracking}  ({100 * report.frames_tracking / n:.1f}%)"),
        ("lock switches",
         f"{report.lock_switches}  (steps > {report.switch_distance:g} px{at})"),
        ("jitter (median / p95)", f"{_fmt(report.jitter_median)} / {_fmt(report.jitter_p95)}"),
        ("speed", f"{report.fps:.1f} frames/s  ({report.seconds:.2f} s; "
                  + ("compiled kernels)" if report.compiled else "pure Python)")),
    ]


def _score_rows(s: Scores) -> list[tuple[str, str]]:
    reacq = ("–" if s.reacquire_mean_frames is None else f"{s.reacquire_mean_frames:.1f}") + \
        f"  ({len(s.reacquire_frames)} occlusions, {s.reacquire_failures} not re-acquired)"
    return [
        ("scored frames", f"{s.frames}  ({s.visible_frames} visible)"),
        ("precision @20 px", _share(s.precision20)),
        ("success AUC", _share(s.auc)),
        ("success @IoU 0.5", _share(s.success50)),
        ("recall (on target)", _share(s.recall)),
        ("false-lock rate", (f"{_share(s.false_lock_rate)}  ({s.false_lock_frames} frames, "
                            f"{s.hidden_lock_frames} while hidden)")),
        ("centre error (mean / median)",
         f"{_fmt(s.centre_error_mean_px)} / {_fmt(s.centre_error_median_px)}"),
        ("target switches", str(s.target_switches)),
        ("re-acquire (mean frames)", reacq),
        ("MOTA", _share(s.mota)),
    ]


def _render(report: EvalReport) -> None:
    d = report.to_dict()
    runs = [report] + ([report.compare] if report.compare is not None else [])
    table = Table(title=f"balloon eval (profile {report.profile}"
                        f"{', target ' + report.target if report.target not in (None, report.profile) else ''}"
                        f"{', legacy' if report.legacy else ''})",
                  show_header=len(runs) > 1, title_justify="left")
    table.add_column(style="bold")
    if len(runs) == 1:
        table.add_column()
    else:
        table.add_column("default" if not report.legacy else "profile")
        table.add_column("legacy")
    w, h = report.resolution_wh
    size = f"{w}x{h}"
    if report.resized:
        iw, ih = report.input_size_wh
        size += f" (resized from {iw}x{ih})"
    pad = [""] * (len(runs) - 1)
    table.add_row("source", report.source, *pad)
    table.add_row("frames", f"{report.frames}  at {size}", *pad)
    if report.truth is not None:
        t = report.truth
        what = f"{t.path} ({t.format}{', ' + t.target if t.target else ''})"
        if report.frames_unlabelled:
            what += f"; {report.frames_unlabelled} frames unlabelled"
        table.add_row("truth", what, *pad)
    columns = [_summary_rows(r) for r in runs]
    if report.scores is not None:
        columns = [c + _score_rows(r.scores) for c, r in zip(columns, runs)
                   if r.scores is not None]
    for k, (label, _) in enumerate(columns[0]):
        table.add_row(label, *(c[k][1] for c in columns))
    if d["csv"]:
        table.add_row("csv", d["csv"], *pad)
    if d["out"]:
        table.add_row("annotated video", d["out"], *pad)
    if report.frames_out_path:
        table.add_row("frame PNGs", f"{report.frames_out_count} in {report.frames_out_path}",
                      *pad)
    if report.plot_paths:
        table.add_row("plots", f"{len(report.plot_paths)} PNGs in "
                               f"{Path(report.plot_paths[0]).parent}", *pad)
    if report.resized:
        iw, ih = report.input_size_wh
        dw, dh = report.resolution_wh
        where = (f"input pixels ({iw}x{ih}); the detector's ({dw}x{dh}) in the CSV's det_* "
                 f"columns" if d["csv"] else
                 f"input pixels ({iw}x{ih}), scaled from the detector's {dw}x{dh}")
        table.add_row("coordinates", where, *pad)
    console.out.print(table)
    if report.out_codec:
        console.out.print(_codec_line(report), soft_wrap=True, highlight=False)


def _codec_line(report: EvalReport) -> str:
    """The one line that says how the annotated video is encoded."""
    from balloon_cli.video import CODEC_NAMES

    name = CODEC_NAMES.get(report.out_codec, report.out_codec)
    line = (f"annotated video codec: {name} ({report.out_codec}), "
            f"{report.input_size_wh[0]}x{report.input_size_wh[1]}")
    if name != "H.264":
        line += "; no H.264 encoder in this OpenCV build (browsers may not play it)"
    return line


def _check_outputs(video: str, profile: str, truth: Path | None, csv_path: Path | None,
                   out: Path | None, plot: Path | None, force: bool,
                   frames_out: Path | None = None) -> str:
    """The output rule (README): before any frame is read. Returns the profile as a path
    when it resolves (so it is resolved, and logged under -v, once), else as given."""
    from balloon_cli import profile as profiles
    from balloon_cli.errors import OutputError
    from balloon_cli.fsio import check_outputs
    from balloon_cli.scoring.eval import plot_files
    from balloon_cli.video import IMAGE_SUFFIXES

    try:
        profile_path = profiles.resolve(profile)
    except BalloonError:
        profile_path = None     # evaluate() says why, in its own words
    outputs: dict[str, Path | None] = {"--csv": csv_path, "--out": out, "--plot": plot,
                                       "--frames-out": frames_out}
    if plot is not None and plot.is_dir():  # the plots it would replace
        outputs.update({f"--plot ({name})": plot / name
                        for name in plot_files(truth is not None)})
    source = Path(video)
    inputs: list[Path | None] = [source, profile_path, truth]
    if source.is_dir() or source.suffix.lower() in IMAGE_SUFFIXES or "%" in source.name \
            or glob.has_magic(video):
        # images (a directory, a pattern, a glob): PNGs written among them would join them
        inputs.append(source if source.is_dir() else source.parent)
    check_outputs(outputs, inputs, force=force, directories=("--plot", "--frames-out"))
    if frames_out is not None and frames_out.is_dir() and not force \
            and any(frames_out.iterdir()):
        raise OutputError(f"--frames-out {frames_out} is not empty",
                          hint="pass --force to write into it (frame_NNNNN.png files of the "
                               "same frames are replaced), or name a new directory")
    return profile if profile_path is None else str(profile_path)


def _stills(video: str, boxes: Path, profile: str, label: str, scene_gap: int,
            as_json: bool, target: str | None = None) -> None:
    from balloon_cli.scoring.scenes import fitted_on, score_boxes
    from balloon_cli.truth.boxes import load_boxes

    from balloon_cli import profile as profiles

    prof = profiles.load_named(profile)
    scored = prof if target is None else prof.with_active(target)
    report = score_boxes(video, boxes, scored, label=label, scene_gap=scene_gap)
    in_sample = fitted_on(scored.require_colour(), load_boxes(boxes).sha256)
    if in_sample:
        console.warn(f"{report.name}'s colour model was fitted from {boxes}: these scores are "
                     f"on the frames it was made from, not a test of other spots (balloon fit "
                     f"--frames ... --boxes {boxes} --check-scenes leaves each scene out)")
    if as_json:
        console.out.print_json(json.dumps({**report.to_dict(), "in_sample": in_sample}))
        return
    print_scenes(report, f"balloon eval (profile {report.name}): '{label}' stills by scene "
                         f"(reset, 3 steps each; hit = chosen blob centred in a {label} box)")


def _warn_pure(report: EvalReport) -> None:
    """One line when the compiled kernels were wanted but not there (a compiler-less
    install, or an edited checkout), with the fix that applies here."""
    from balloon_cli._native import enabled, fix_hint

    if not report.compiled and not report.float32 and enabled():
        console.warn(f"the compiled kernels are not installed: pure Python ran (about half "
                     f"the speed); {fix_hint()}")


def _warn_partial(report: EvalReport) -> None:
    """Partial results are never silent: a file that ended before the frames its container
    declares, and labelled frames that were not scored."""
    if report.frames_declared is not None and report.frames < report.frames_declared:
        console.warn(f"{report.source}: {report.frames} frames decoded of the "
                     f"{report.frames_declared} its container declares (truncated or damaged?)"
                     f"; the scores cover the {report.frames} only")
    if report.truth_unscored:
        console.warn(f"{report.truth_unscored} labelled frames of {report.truth.path} were "
                     f"not scored: they are not among the decoded frames")


def _usage(message: str) -> typer.Exit:
    console.error(message)
    return typer.Exit(EXIT_USAGE)


def _parse_fail_under(items: list[str]) -> dict[str, float]:
    limits: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise _usage(f"--fail-under {item!r}: expected METRIC=VALUE, e.g. precision20=0.8")
        if name not in FAIL_UNDER_METRICS:
            raise _usage(f"--fail-under: unknown metric {name!r} "
                         f"(valid: {', '.join(FAIL_UNDER_METRICS)})")
        try:
            limit = float(value)
        except ValueError:
            limit = math.nan
        if not math.isfinite(limit):
            raise _usage(f"--fail-under {name}={value.strip()!r}: the limit must be a number")
        limits[name] = limit
    return limits


@app.command("eval")
def eval_(
    video: str = typer.Argument(..., help="Video file, image sequence (image_%04d.jpg), "
                                          "directory or glob of images."),
    profile: str = typer.Option(..., "--profile", "-p", help="Profile NAME "
                                                             "(./profiles/NAME.toml) or path."),
    target: str = typer.Option(None, "--target", help="The colour target to look for, of a "
                                                      "profile with several (e.g. purple) "
                                                      "[default: its active one]."),
    csv_path: Path = typer.Option(None, "--csv", help="Write one CSV row per frame."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    out: Path = typer.Option(None, "--out", help="Write an annotated video at the input's "
                             "resolution (H.264 when OpenCV can, else mp4v; the report says "
                             "which): confidence heat map, chosen blob, track cross, "
                             "uncertainty, truth box, frame number, lock state, score."),
    frames_out: Path = typer.Option(None, "--frames-out", metavar="DIR",
                                    help="Write DIR/frame_NNNNN.png per frame: the frame with "
                                    "overlays, the confidence map, the grid's values and "
                                    "the mask (an existing non-empty DIR needs --force)."),
    start: int = typer.Option(0, "--start", min=0, help="First frame index (0-based)."),
    end: int = typer.Option(None, "--end", min=1, help="Stop before this frame index."),
    stride: int = typer.Option(1, "--stride", min=1, help="Take every N-th frame."),
    truth: Path = typer.Option(None, "--truth", help="Ground truth to score against: "
                               "MOTChallenge gt.txt, CSV frame,x,y,w,h[,visible] "
                               "(balloon synth's), CVAT XML 1.1, or a boxes CSV "
                               "file,label,x,y,w,h of still frames (scored per scene)."),
    label: str = typer.Option("green", "--label", help="With a boxes CSV: the target label."),
    scene_gap: int = typer.Option(10, "--scene-gap", min=1, help="With a boxes CSV and no "
                                  "scene column: a frame-number jump larger than this starts "
                                  "a new scene."),
    truth_id: int = typer.Option(None, "--truth-id", help="The target's id in a "
                                 "MOTChallenge file (or CVAT track id)."),
    truth_label: str = typer.Option(None, "--truth-label", help="The target's label in a "
                                    "CVAT file."),
    margin: float = typer.Option(10.0, "--margin", help="On target = track point inside "
                                 "the truth box grown by this many pixels."),
    plot: Path = typer.Option(None, "--plot", metavar="DIR", help="Write PNG plots into "
                              "DIR: trajectory.png and timeline.png (track, confidence, "
                              "lock over time); with --truth also error.png, precision.png "
                              "and success.png."),
    fail_under: list[str] = typer.Option(None, "--fail-under", metavar="METRIC=VALUE",
                                         help="Exit 3 when a score is below VALUE "
                                         f"(repeatable; {', '.join(FAIL_UNDER_METRICS)})."),
    compare: Compare = typer.Option(None, "--compare",
                                    help="Run the clip again with legacy = true and show both."),
    float32: bool = typer.Option(False, "--float32", help="Decide in single precision, as "
                                 "the Nicla's MicroPython does (slower)."),
    force: bool = typer.Option(False, "--force", help="Replace existing --csv/--out/--plot "
                                                      "files, write into a non-empty "
                                                      "--frames-out DIR."),
) -> None:
    """Run the camera's detector offline, frame by frame, and summarise the track.

    Without ground truth it reports detections, lock time, lock switches and the
    jitter of the locked track. With --truth it also scores the track: precision at
    20 px, success AUC, recall, false-lock rate, target switches, re-acquisition
    time and MOTA (see balloon_cli.scoring.metrics for the rules). Positions (CSV, JSON,
    plots, videos) are in the input's pixels; the CSV's det_* columns are the detector's.
    """
    if end is not None and end <= start:
        raise typer.BadParameter(f"must be greater than --start ({start})", param_hint="--end")
    limits = _parse_fail_under(fail_under or [])
    if not (math.isfinite(margin) and margin >= 0):
        raise _usage(f"--margin must be >= 0 pixels, got {margin:g}")
    for flag, value in (("--fail-under", limits),
                        ("--truth-id", truth_id), ("--truth-label", truth_label)):
        if value is not None and value != {} and truth is None:
            raise _usage(f"{flag} needs --truth FILE")
    from balloon_cli.truth.boxes import is_boxes_file

    profile = _check_outputs(video, profile, truth, csv_path, out, plot, force, frames_out)

    if truth is not None and is_boxes_file(truth):
        for flag, value in (("--csv", csv_path), ("--out", out), ("--plot", plot),
                            ("--frames-out", frames_out),
                            ("--fail-under", limits or None), ("--compare", compare),
                            ("--truth-id", truth_id), ("--truth-label", truth_label)):
            if value is not None:
                raise _usage(f"{flag} does not apply to still frames scored with a boxes CSV")
        _stills(video, truth, profile, label, scene_gap, as_json, target)
        return
    kwargs = dict(start=start, end=end, stride=stride, csv_path=csv_path, out_path=out,
                  float32=float32, target=target, plot_dir=plot, frames_out=frames_out)
    if truth is not None:
        kwargs.update(truth=truth, truth_id=truth_id, truth_label=truth_label,
                      margin_px=margin)
    if compare is not None:
        kwargs.update(compare_legacy=True)
    from balloon_cli.scoring.eval import evaluate  # here: it loads the detector (OpenCV, imlib)

    if not as_json and console.err.is_terminal:
        with Progress(TextColumn("eval"), BarColumn(), MofNCompleteColumn(),
                      TimeRemainingColumn(), console=console.err, transient=True) as bar:
            task = bar.add_task("eval", total=None)

            def progress(done: int, total: int | None) -> None:
                bar.update(task, completed=done, total=total)

            report = evaluate(video, profile, progress=progress, **kwargs)
    else:
        report = evaluate(video, profile, **kwargs)
    if as_json:
        console.out.print_json(json.dumps(report.to_dict()))
    else:
        _render(report)
    _warn_pure(report)
    _warn_partial(report)
    if limits and report.scores is not None:
        from balloon_cli.scoring.metrics import check_fail_under

        short = check_fail_under(report.scores, limits)
        if short:
            console.error("below --fail-under: " + ", ".join(map(str, short)))
            raise typer.Exit(EXIT_THRESHOLD)
