"""`balloon profile`: show, check and import profiles."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from balloon_cli import profile as profiles
from balloon_cli.cli import console
from balloon_cli.cli.app import app

profile_app = typer.Typer(help="Show, check and import profiles.", no_args_is_help=True)
app.add_typer(profile_app, name="profile")


@profile_app.command("show")
def show(
    name: str = typer.Argument(..., help="Profile NAME (./profiles/NAME.toml) or path."),
    as_json: bool = typer.Option(False, "--json", help="Print the profile as JSON."),
) -> None:
    """Print a profile after validating it (with the derived precision matrix)."""
    path = profiles.resolve(name)
    p = profiles.load(path)
    if as_json:
        console.out.print_json(json.dumps({"path": str(path), **profiles.to_dict(p)}))
    else:
        console.out.print(f"# {path}", markup=False)
        console.out.print(profiles.dumps(p), markup=False, end="", soft_wrap=True)


@profile_app.command("list")
def list_(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """List the profiles in ./profiles and the examples shipped with balloon."""
    from balloon_cli.resources import example_profiles

    found = {p.stem: p for p in sorted(profiles.profiles_dir().glob("*.toml"))}
    shipped = {k: v for k, v in example_profiles().items() if k not in found}
    rows = [{"name": k, "path": str(v), "shipped": False} for k, v in found.items()]
    rows += [{"name": k, "path": str(v), "shipped": True} for k, v in shipped.items()]
    if as_json:
        console.out.print_json(json.dumps(rows))
        return
    for row in rows:
        console.out.print(f"{row['name']:<16} {row['path']}" +
                           ("  (example shipped with balloon)" if row["shipped"] else ""),
                           markup=False)


@profile_app.command("import")
def import_(
    script: Path = typer.Argument(..., help="The seed's OpenMV script (detection.py); it is "
                                            "read, never run."),
    output: str = typer.Option(None, "-o", "--output",
                               help="Profile to write: NAME (./profiles/NAME.toml) or a path. "
                                    "Default: the script's name."),
    name: str = typer.Option(None, "--name", help="Profile name (default: the output's "
                                                  "file name)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing profile."),
    as_json: bool = typer.Option(False, "--json", help="Print what was read as JSON."),
) -> None:
    """Read the constants of a seed detection.py into a legacy profile (balloon eval then
    equals the script): what was found (with its line), what stays default, what was not
    importable."""
    from balloon_cli.firmware.script_import import import_script
    from balloon_cli.fsio import check_outputs

    target = profiles.resolve(output if output else script.stem, for_writing=True)
    check_outputs({"-o": target}, [script], force=force, makes_parent=("-o",))
    result = import_script(script, name=name or target.stem)
    profiles.dump(result.profile, target)
    data = {"profile": str(target), **result.to_dict()}
    for note in result.notes:
        console.warn(note)
    if as_json:
        console.out.print_json(json.dumps(data))
        return
    table = Table(title=escape(f"{script} → {target} (legacy profile {result.profile.name!r})"),
                  title_justify="left")
    table.add_column("key", no_wrap=True)
    table.add_column("value")
    table.add_column("where", style="dim")
    for key, found in data["found"].items():   # values as plain lists, as --json has them
        table.add_row(escape(key), escape(repr(found["value"])), escape(found["where"]))
    console.out.print(table)
    if result.missing:
        console.out.print("not in the script (seed default kept): " + ", ".join(result.missing),
                          markup=False)
    for what, line, reason in result.unresolved:
        console.out.print(f"unresolved (seed default kept): {what} (line {line}): {reason}",
                          markup=False)


@profile_app.command("set")
def set_(
    name: str = typer.Argument(..., help="Profile NAME (./profiles/NAME.toml) or path."),
    assignments: list[str] = typer.Argument(..., metavar="KEY=VALUE...",
                                            help="e.g. detector.sensitivity=2.5, "
                                                 "output.uart=on, output.uart.baud=921600, "
                                                 "output.usb=false, colour.active=purple."),
    as_json: bool = typer.Option(False, "--json", help="Print the profile as JSON."),
) -> None:
    """Change values of a profile, validated first; only the changed sections are rewritten.

    Colour models come from `balloon fit`; here only which target is active.
    """
    from balloon_cli.profile_edit import set_file

    path = profiles.resolve(name)
    new = set_file(path, assignments)
    if as_json:
        console.out.print_json(json.dumps({"path": str(path), **profiles.to_dict(new)}))
    else:
        console.out.print(f"{path}: set " + ", ".join(assignments), markup=False)
