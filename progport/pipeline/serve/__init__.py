"""``progport serve``: a local HTTP JSON service on the public Policy API (docs/real-robot.md, "Server").

The policy is loaded once; ``POST /act`` answers what ``progport act`` prints, ``POST /parse`` what
``progport parse --json`` prints, ``GET /health`` which backends are loaded. FastAPI and uvicorn are the
``serve`` extra: they are imported only by ``app.py`` and ``run.py``, which only the serve command
imports, so no other command pays for them; ``check_installed`` says how to install them.
"""

from __future__ import annotations

import importlib.util

from progport.errors import ConfigError
from progport.requirements import DependencyError, check_installed

INSTALL_HINT = "pip install 'progport[serve]'"
PACKAGES = ("fastapi", "uvicorn")


def check_serve_installed() -> None:
    """One ``DependencyError`` naming the ``serve`` extra when FastAPI or uvicorn is missing (or
    outside the range pyproject.toml declares), before anything is loaded."""
    missing = [name for name in PACKAGES if not _importable(name)]
    if missing:
        raise DependencyError(
            f"progport serve needs {' and '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} "
            f"not installed ({INSTALL_HINT})"
        )
    for name in PACKAGES:
        try:
            check_installed(name, "progport serve")
        except DependencyError as err:
            if "declares no requirement" in str(err):  # an install older than the serve extra
                continue
            raise


def _importable(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):  # a broken install, or a module blocked in sys.modules
        return False


def check_servable(grounding: str | None) -> None:
    """A privileged grounding (``gt``, ``oracle``) reads the simulator's segmentation, which a request
    does not carry: refused before the policy loads."""
    if grounding is None:
        return
    from progport.backends.grounding.base import GROUNDING

    if getattr(GROUNDING.get(grounding), "privileged", False):
        raise ConfigError(
            f"--grounding {grounding} reads the simulator's segmentation, which a request cannot carry; "
            "serve a vision-only grounding (learned, maskclip)"
        )
