"""A content-addressed folder of generated assets, safe under concurrent builders.

Each asset is identified by a kind and its parameters; the folder name is a hash of both, so a
changed generator version or parameter never reuses a stale file. Builds go to a temporary folder
that is renamed into place, so parallel workers and interrupted builds never expose half an asset.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

ASSET_VERSION = 1  # bump when any generator changes its output
ENV_VAR = "PROGPORT_CACHE"


def default_cache_dir() -> Path:
    """``$PROGPORT_CACHE`` or ``~/.cache/progport`` (``$XDG_CACHE_HOME`` respected)."""
    if env := os.environ.get(ENV_VAR):
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "progport"


class AssetCache:
    """Builds assets once into ``root/assets/<kind>-<hash>/`` and returns the path of their main file."""

    def __init__(self, root: str | os.PathLike[str] | None = None) -> None:
        self.root = Path(root) if root is not None else default_cache_dir()

    def key(self, kind: str, params: Mapping[str, Any]) -> str:
        blob = json.dumps({"kind": kind, "params": params, "v": ASSET_VERSION}, sort_keys=True, default=str)
        return f"{kind}-{hashlib.sha256(blob.encode()).hexdigest()[:16]}"

    def get(
        self,
        kind: str,
        params: Mapping[str, Any],
        build: Callable[[Path], str],
    ) -> Path:
        """Return ``folder/<main file>``; ``build(folder)`` writes the files and returns the main file's name."""
        folder = self.root / "assets" / self.key(kind, params)
        marker = folder / ".main"
        if marker.exists():
            return folder / marker.read_text().strip()
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = folder.parent / f".{folder.name}.{secrets.token_hex(8)}"  # named first: see io.atomic
        try:
            tmp.mkdir()
            main = build(tmp)
            (tmp / ".main").write_text(main)
            try:
                os.replace(tmp, folder)
            except OSError:  # another process finished first; its copy is identical
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return folder / marker.read_text().strip()
