"""`stsmc controllers`: every registered controller — the built-ins and the plugins found as
entry points in the group `stsmc.controllers` — with its design factors."""

from __future__ import annotations

import typer

from stsmc.cli.common import handles_errors


def register(app: typer.Typer) -> None:
    @app.command()
    @handles_errors
    def controllers() -> None:
        """List the registered controllers (built in, and plugins' entry points)."""
        from stsmc.pipeline.config import ParamsError
        from stsmc.pipeline.controllers.registry import (
            ENTRY_POINT_GROUP,
            controller_names,
            get_spec,
        )
        from stsmc.pipeline.studies.scenarios import controller_design_factors

        for name in controller_names():
            try:
                spec = get_spec(name)
            except ParamsError as exc:  # a broken plugin: listed with why, the others still
                typer.echo(f"{name:<16} {'plugin, not loadable':<30} {exc}")
                continue
            kind = "built in" if spec.builtin else f"plugin ({ENTRY_POINT_GROUP})"
            factors = ", ".join(controller_design_factors(name)) or "none"
            typer.echo(f"{name:<16} {kind:<30} {spec.description or spec.label}; "
                       f"design factors: {factors}")
