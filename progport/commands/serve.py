"""``progport serve``: the policy loaded once behind a local HTTP JSON service (``/act``, ``/parse``, ``/health``).

Checked before any work: the ``serve`` extra is installed (``pip install 'progport[serve]'``), the
options and the port (bound first: a port in use is one ``error:`` line, exit 2). Then the policy
loads, the server listens and one line ``serving on http://HOST:PORT`` is printed (stdout). Bound to
127.0.0.1 unless ``--host`` says otherwise (a warning on stderr then: there is no authentication).
SIGINT and SIGTERM finish the requests in flight and exit 0. The app is
``progport.pipeline.serve.app.make_app`` (docs/real-robot.md, "Server").
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from progport.commands import _options as opt

if TYPE_CHECKING:
    from progport.pipeline.config import RunConfig
    from progport.pipeline.serve.limits import ServeLimits

DEFAULT_PORT = 8765


def register(app: typer.Typer) -> None:
    """Add ``progport serve`` to the app."""

    @app.command("serve")
    def serve(
        host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on (0.0.0.0: every interface)."),
        port: int = typer.Option(DEFAULT_PORT, "--port", help="TCP port (0: any free one, printed)."),
        grounding: str | None = opt.grounding_option("learned"),
        action: str = opt.action_option("transporter"),
        checkpoint: Path | None = opt.checkpoint_option(),
        clip_checkpoint: Path | None = opt.clip_checkpoint_option(),
        grounding_checkpoint: Path | None = opt.grounding_checkpoint_option(),
        grounding_option: list[str] | None = opt.grounding_settings_option(),
        device: str = opt.device_option(),
        lexicon: Path | None = opt.lexicon_option(),
        min_confidence: float | None = opt.min_confidence_option(
            'HTTP 200, "ok": false; a request\'s min_confidence overrides it'
        ),
        max_body_mb: float = typer.Option(
            8.0, "--max-body-mb", help="Largest request body in MiB (over it: HTTP 413, before it is read)."
        ),
        threads: int | None = opt.threads_option(),
    ) -> None:
        """Serve the policy over HTTP: POST /act and /parse, GET /health (JSON)."""
        from pydantic import ValidationError

        from progport.errors import ConfigError
        from progport.pipeline.api import checked_min_confidence
        from progport.pipeline.serve import check_servable, check_serve_installed
        from progport.pipeline.serve.limits import ServeLimits
        from progport.pipeline.training.run import check_threads

        check_serve_installed()
        threshold = None if min_confidence is None else checked_min_confidence(min_confidence)
        try:
            limits = ServeLimits(max_body_mb=max_body_mb)
        except ValidationError as err:
            raise ConfigError(f"--max-body-mb: {err.errors()[0]['msg']}, got {max_body_mb:g}") from None
        check_threads(threads)
        _, config = opt.policy_config(
            "learned",
            grounding=grounding,
            action=action,
            device=device,
            checkpoint=checkpoint,
            clip_checkpoint=clip_checkpoint,
            grounding_checkpoint=grounding_checkpoint,
            grounding_options=grounding_option,
            lexicon=lexicon,
            check=check_servable,  # before the configuration, as before
        )
        _serve(config, host, port, limits, threshold, threads)


def _serve(
    config: RunConfig, host: str, port: int, limits: ServeLimits, threshold: float | None, threads: int | None
) -> None:
    """Bind, load, serve until a signal (the pipeline does the work; this prints what the user sees)."""
    from progport.pipeline.api import Policy
    from progport.pipeline.serve.app import make_app
    from progport.pipeline.serve.run import bind, serve
    from progport.pipeline.training.run import set_threads

    bound = bind(host, port)  # before the policy loads: a port in use is an error at once
    try:
        if not bound.loopback:
            typer.echo(
                f"warning: serving on {bound.host}, reachable from other machines, with no authentication",
                err=True,
            )
        set_threads(threads)
        policy = Policy.from_config(config)
        app = make_app(policy, limits, threshold)
    except BaseException:
        bound.sock.close()
        raise
    stopped = serve(app, bound, lambda url: typer.echo(f"serving on {url}"))
    if stopped is not None:
        typer.echo(f"stopped ({stopped})", err=True)
