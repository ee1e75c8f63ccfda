"""A handle on one PyBullet physics client: ``client.loadURDF(...)`` calls pybullet with its client id.

Like ``pybullet_utils.bullet_client.BulletClient``, but the bound functions are cached (attribute
lookups are a measurable cost at thousands of calls per episode), closing is idempotent, and
garbage collection at interpreter exit never prints errors.
"""

from __future__ import annotations

import functools
import inspect
from typing import Any


class Client:
    """One DIRECT PyBullet client (never the implicit default client)."""

    def __init__(self) -> None:
        import pybullet

        self._pybullet = pybullet
        self._id: int = pybullet.connect(pybullet.DIRECT)

    @property
    def id(self) -> int:
        """The PyBullet client id (-1 once closed)."""
        return self._id

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        attribute = getattr(self._pybullet, name)
        if inspect.isbuiltin(attribute):
            bound = functools.partial(attribute, physicsClientId=self._id)
            self.__dict__[name] = bound  # later lookups skip __getattr__
            return bound
        return attribute

    def close(self) -> None:
        """Disconnect (idempotent)."""
        if self._id >= 0:
            try:  # noqa: SIM105 - contextlib may be gone when a finaliser runs at interpreter shutdown
                self._pybullet.disconnect(physicsClientId=self._id)
            except Exception:
                pass
            self._id = -1

    def __del__(self) -> None:
        try:  # noqa: SIM105 - as in close(); a finaliser must not raise
            self.close()
        except Exception:
            pass
