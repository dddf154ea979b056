"""Fixtures of the `balloon view` tests: a small synthetic clip, a running view session."""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import cv2
import pytest

from balloon_cli.device.emulator import shutdown_all

from .viewclip import REPO, clip_frame


@pytest.fixture(autouse=True)
def _power_off_emulators():
    yield
    shutdown_all()


@pytest.fixture(scope="session")
def view_clip(tmp_path_factory) -> Path:
    """40 frames of :func:`clip_frame` as an mp4 at 30 fps."""
    path = tmp_path_factory.mktemp("clips") / "view.mp4"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (240, 160))
    for i in range(40):
        out.write(clip_frame(i))
    out.release()
    return path


@pytest.fixture
def green_profile(tmp_path: Path) -> Path:
    """A copy of profiles/green-samples.toml (the fit writes into it)."""
    path = tmp_path / "view-profile.toml"
    shutil.copyfile(REPO / "profiles" / "green-samples.toml", path)
    return path


class Running:
    """A view session streaming from the emulated camera in a thread, and its web server.

    ``frames`` holds every frame as the camera sent it (cell means and JPEG), by number.
    """

    def __init__(self, session, server, port: str) -> None:
        from balloon_cli.device import open_transport
        from balloon_cli.view.session import run_view

        self.session, self.server = session, server
        self.frames: dict[int, object] = {}
        self.stop = threading.Event()
        self.end = None
        self.error: BaseException | None = None
        take = session.on_frame

        def on_frame(frame) -> None:
            self.frames[frame.grid.frame] = frame
            take(frame)

        session.on_frame = on_frame

        def camera() -> None:
            try:
                with open_transport(port) as transport:
                    self.end = run_view(transport, session, stop=self.stop)
            except BaseException as exc:  # noqa: BLE001 - reported by the test
                self.error = exc

        self.thread = threading.Thread(target=camera, daemon=True)
        self.thread.start()

    def wait_frames(self, n: int, timeout: float = 30.0) -> None:
        import time

        deadline = time.monotonic() + timeout
        while self.session.frames < n:
            assert self.error is None, self.error
            assert time.monotonic() < deadline, f"only {self.session.frames} frames arrived"
            time.sleep(0.05)

    def halt(self) -> None:
        """Stop the camera (the last frame stays on the page)."""
        self.stop.set()
        self.thread.join(timeout=30)
        assert not self.thread.is_alive()
        assert self.error is None, self.error

    def close(self) -> None:
        if self.thread.is_alive():
            self.halt()
        self.server.stop()


@pytest.fixture
def running(tmp_path: Path, view_clip: Path, green_profile: Path):
    """A :class:`Running` view of the clip with the green profile, CSVs in tmp_path."""
    from balloon_cli.view.server import ViewServer
    from balloon_cli.view.session import ViewSession

    session = ViewSession(str(green_profile), side="center",
                          samples=tmp_path / "target.csv", background=tmp_path / "bg.csv")
    server = ViewServer(session, ("127.0.0.1", 0)).start()
    run = Running(session, server, f"emu://nicla?video={view_clip}")
    yield run
    run.close()
