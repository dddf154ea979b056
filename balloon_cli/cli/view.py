"""`balloon view`: the camera live in a local web page, with overlays and teach-by-dragging."""

from __future__ import annotations

from pathlib import Path

import typer

from balloon_cli.cli import console
from balloon_cli.cli.app import app
from balloon_cli.cli.device import PORT_HELP, Side


@app.command()
def view(
    port: str = typer.Option(None, "--port", "-p", help=PORT_HELP),
    profile: str = typer.Option(None, "--profile", help="Profile to view with and to fit "
                                                        "into: NAME (./profiles/NAME.toml) or "
                                                        "a path; created by the fit if "
                                                        "missing."),
    side: Side = typer.Option("center", "--side", help="The sampling block to draw and "
                                                       "measure."),
    listen: str = typer.Option(None, "--listen", metavar="HOST:PORT",
                               help="Where to serve the page [default: 127.0.0.1 on a free "
                                    "port]; another host than loopback exposes the camera on "
                                    "the network."),
    samples: Path = typer.Option(Path("samples-view.csv"), "--samples",
                                 help="CSV the target drags append to."),
    background: Path = typer.Option(Path("background-view.csv"), "--background",
                                    help="CSV the background drags append to."),
    quality: int = typer.Option(80, "--quality", "-q", min=1, max=100,
                                help="JPEG quality on the camera (1-100)."),
    no_browser: bool = typer.Option(False, "--no-browser", help="Print the URL only."),
) -> None:
    """Show the camera live in a web page; drag rectangles to teach, then fit (Ctrl-C stops).

    A drag appends the camera's grid cells inside the rectangle to --samples (or, in
    background mode, --background), as balloon sample --cells X,Y,W,H does; the fit button
    runs balloon fit SAMPLES --background BACKGROUND --profile PROFILE.
    """
    import webbrowser

    from balloon_cli.device import open_transport
    from balloon_cli.view.server import ViewServer, is_loopback, parse_listen
    from balloon_cli.view.session import ViewSession, run_view

    host, http_port = parse_listen(listen, allow_remote=listen is not None)
    if not is_loopback(host):
        console.warn(f"serving on {host}: anyone who can reach this machine can see the "
                     f"camera and write samples")
    session = ViewSession(profile, side=side, samples=samples, background=background)
    server = ViewServer(session, (host, http_port))
    try:
        with open_transport(port) as transport:
            server.start()
            console.out.print(server.url, markup=False)
            console.err.print("balloon view: Ctrl-C stops", markup=False)
            if not no_browser:
                webbrowser.open(server.url)
            end = run_view(transport, session, quality=quality)
    except KeyboardInterrupt:  # Ctrl-C is how this command normally ends: exit 0
        session.close()
        end = None
    finally:
        server.stop()
    rows = session.status()["rows"]
    if rows["target"] or rows["background"]:
        console.err.print(f"{rows['target']} target samples in {samples}, "
                          f"{rows['background']} background samples in {background}",
                          markup=False)
    if end is not None and end.error is not None:
        raise end.error
    console.err.print("view stopped", markup=False)
