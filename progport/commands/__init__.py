"""CLI command modules; each defines ``register(app: typer.Typer) -> None`` (see ``progport.cli``)."""
