"""``progport model info``: parameters and FLOPs of the Transporter action networks per profile or checkpoint,
and the size and provenance of a learned-grounding checkpoint."""

from __future__ import annotations

from pathlib import Path

import typer

from progport.io import jsonfile


def register(app: typer.Typer) -> None:
    """Add the ``progport model`` command group to the app."""
    model_app = typer.Typer(help="Inspect the learned action modules.", no_args_is_help=True)
    app.add_typer(model_app, name="model")

    @model_app.command("info")
    def info(
        run: Path | None = typer.Argument(
            None, help="Training run folder or checkpoint file to describe (same as --checkpoint)."
        ),
        profile: str = typer.Option(
            "cpu-small", "--profile", help="Profile to describe: cpu-small or paper."
        ),
        checkpoint: Path | None = typer.Option(
            None, "--checkpoint", help="Describe this checkpoint instead."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Print parameter counts and FLOPs per action of Q_pick and Q_place (a learned-grounding
        checkpoint: its parameters, concepts and network settings); with either, what trained and selected it."""
        from progport.backends.action.transporter.config import profile as get_profile
        from progport.backends.action.transporter.model import build_model
        from progport.backends.action.transporter.model_io import load_model, summarize
        from progport.errors import ConfigError

        if run is not None and checkpoint is not None and run != checkpoint:
            raise ConfigError(f"give the run once: {run} as argument or --checkpoint {checkpoint}, not both")
        checkpoint = checkpoint if checkpoint is not None else run
        if checkpoint is not None and _is_grounding(checkpoint):
            _grounding_info(checkpoint, as_json)
            return
        provenance: dict[str, object] = {}
        if checkpoint is not None:
            model, metadata = load_model(checkpoint)
            source = str(checkpoint)
            # what trained it (split, seeds) and what selected it (``progport select``), where recorded
            provenance = {k: metadata[k] for k in PROVENANCE if k in metadata}
        else:
            model = build_model(get_profile(profile).model)
            source = f"profile {profile}"
        summary = summarize(model)
        if as_json:
            typer.echo(jsonfile.dumps({"source": source, **summary.as_dict(), **provenance}))
        else:
            typer.echo(f"{source}:")
            typer.echo(summary.as_text())
            for key, value in provenance.items():
                typer.echo(f"{key.replace('_', ' ')}: {jsonfile.dumps(value)}")


PROVENANCE = ("trained_on", "selected_by")  # what trained a checkpoint and what selected it (issue 28)


def _is_grounding(path: Path) -> bool:
    """Whether ``path`` (a file or run folder) holds a learned-grounding checkpoint, by its format tag."""
    from progport.backends import sealed
    from progport.backends.grounding.learned.checkpoint import FORMAT, MODEL_FILE

    target = path / MODEL_FILE if path.is_dir() else path
    return target.is_file() and sealed.file_format(target) == FORMAT


def _grounding_info(path: Path, as_json: bool) -> None:
    """``progport model info`` of a learned-grounding checkpoint: size, concepts, network, provenance."""
    from progport.backends.grounding.learned.checkpoint import load

    loaded = load(path)
    provenance = {k: loaded.metadata[k] for k in PROVENANCE if k in loaded.metadata}
    summary = {
        "source": str(path),
        "kind": "learned-grounding",
        "parameters": sum(p.numel() for p in loaded.net.parameters()),
        "concepts": len(loaded.embeddings),
        "net": loaded.net.config.model_dump(mode="json"),
    }
    if as_json:
        typer.echo(jsonfile.dumps({**summary, **provenance}))
        return
    typer.echo(f"{path}: learned grounding")
    typer.echo(f"  parameters: {summary['parameters']:,}")
    typer.echo(f"  concepts:   {summary['concepts']} (embedded in the file)")
    for key, value in provenance.items():
        typer.echo(f"{key.replace('_', ' ')}: {jsonfile.dumps(value)}")
