"""`balloon profile`: show and check profiles."""

from __future__ import annotations

import json

import typer

from balloon_cli import profile as profiles
from balloon_cli.cli import console
from balloon_cli.cli.app import app

profile_app = typer.Typer(help="Show and check profiles.", no_args_is_help=True)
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
