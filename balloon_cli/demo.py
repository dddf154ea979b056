"""`make demo`: the whole workflow on data the project makes itself (no camera, no ../shared).

Run as ``python -m balloon_cli.demo OUTDIR``. Each step prints the `balloon` command it
runs, then that command's own output, so what you see is what you would type.
"""

from __future__ import annotations

import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path



def _step(title: str) -> None:
    print(f"\n=== {title}", flush=True)


def _balloon(*args: str) -> None:
    print("$ balloon " + " ".join(shlex.quote(a) for a in args), flush=True)
    result = subprocess.run([sys.executable, "-m", "balloon_cli", *args])
    if result.returncode != 0:
        print(f"demo: `balloon {args[0]}` failed with exit code {result.returncode}",
              file=sys.stderr)
        raise SystemExit(result.returncode)


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "out/demo")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    held, scene = out / "held.mp4", out / "scene.mp4"
    profile, samples, plot = out / "green.toml", out / "green.csv", out / "green_fit.png"
    for stale in (profile, samples):
        stale.unlink(missing_ok=True)  # every run starts from the seed's defaults

    _step("0. make the camera's view: a balloon held still in front of it, and a test scene")
    # --force: a second run of the demo replaces what the first one wrote (the output rule)
    _balloon("synth", "-o", str(held), "--scene", "clean", "--motion", "0", "--fast-moves", "0",
             "--frames", "60", "--seed", "7", "--force")
    _balloon("synth", "-o", str(scene), "--scene", "occlusion", "--frames", "150", "--force")
    held_port = f"emu://nicla?video={held}"

    _step("1. gains: let AWB/AE settle on the (emulated) camera and store the registers")
    _balloon("gains", "--port", held_port, "--profile", str(profile))

    _step("2. sample the held balloon's LAB A/B cell means over the serial link")
    _balloon("sample", "--side", "center", "--port", held_port, "--profile", str(profile),
             "--frames", "60", "-o", str(samples))

    _step("3. fit the colour model into the profile (only [colour] changes)")
    _balloon("fit", str(samples), "-o", str(profile), "--name", "green", "--robust",
             "--plot", str(plot), "--force")

    _step("4. render main.py from the profile, flash it to the camera, check that it runs")
    camera = f"emu://nicla?video={scene}&flash={out / 'flash'}"  # /flash kept between commands
    _balloon("flash", "--profile", str(profile), "--port", camera)

    _step("5. watch the camera's per-frame lines (the detector running on the camera)")
    _balloon("monitor", "--port", camera, "--frames", "40")

    _step("6. run the same detector offline on the same scene and score it against the truth")
    _balloon("eval", str(scene), "--profile", str(profile), "--truth", str(out / "scene.csv"),
             "--compare", "legacy", "--csv", str(out / "eval.csv"), "--plot", str(out / "plots"),
             "--force")

    _step("7. the robot link: UART4 on, flash, read the packets as the flight controller would")
    robot = out / "robot.toml"
    shutil.copyfile(profile, robot)
    _balloon("profile", "set", str(robot), "output.uart=on", "output.uart.baud=115200")
    # a camera on two pseudo-terminals, USB and UART4, as a real one is wired to a robot
    print(f"$ balloon emulate --video {shlex.quote(str(scene))} &", flush=True)
    emulator = subprocess.Popen([sys.executable, "-m", "balloon_cli", "emulate", "--video",
                                 str(scene)], stdout=subprocess.PIPE, text=True)
    try:
        usb = emulator.stdout.readline().strip()
        uart = emulator.stdout.readline().strip().rpartition(" ")[2]
        print(f"USB: {usb}, UART4: {uart}", flush=True)
        _balloon("flash", "--profile", str(robot), "--port", usb)
        _balloon("monitor", "--uart", uart, "--baud", "115200", "--frames", "20")
    finally:
        emulator.send_signal(signal.SIGINT)  # Ctrl-C: its normal end
        emulator.wait(10)

    print(f"\ndemo finished in {time.perf_counter() - started:.1f} s; files in {out}/ "
          f"(the fit: {plot}; the scores: {out / 'plots'}/)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
