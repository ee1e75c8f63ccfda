"""Running the service: bind the port first (a port in use is one error before the policy loads), then
serve with uvicorn on a worker thread until SIGINT or SIGTERM, which shut it down cleanly.

The main thread only waits, so the CLI's handlers (``progport.signals.interrupts_alike``) turn either
signal into ``KeyboardInterrupt`` there; uvicorn, off the main thread, installs none of its own. The
first signal asks the server to finish the requests in flight (``GRACE_S`` at most) and the command
returns normally (exit 0); a second one cuts the wait short.
"""

from __future__ import annotations

import asyncio
import errno
import ipaddress
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from progport.errors import ConfigError, DataError

GRACE_S = 5.0
"""How long a stopping server waits for the requests in flight."""


@dataclass(frozen=True)
class Bound:
    """A socket bound to ``host``:``port`` (the real port when 0 was asked for), not yet listening."""

    sock: socket.socket
    host: str
    port: int

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    @property
    def loopback(self) -> bool:
        """Whether only this machine can reach it."""
        try:
            return ipaddress.ip_address(self.host.split("%")[0]).is_loopback
        except ValueError:  # pragma: no cover - getaddrinfo gives numeric addresses
            return False


def bind(host: str, port: int) -> Bound:
    """A TCP socket bound to ``host``:``port`` (0: any free port); a port in use, a host that is not an
    address of this machine or a port out of range is one ConfigError."""
    if not 0 <= port <= 65535:
        raise ConfigError(f"--port must be in [0, 65535], got {port}")
    try:
        found = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as err:
        raise ConfigError(f"--host {host!r}: not a name or address of this machine ({err})") from None
    family, kind, proto, _, address = found[0]
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError as err:
        sock.close()
        if err.errno == errno.EADDRINUSE:
            raise ConfigError(
                f"--port {port}: {host}:{port} is already in use (another server?); choose another "
                "--port, or 0 for any free one"
            ) from None
        raise ConfigError(f"--host {host} --port {port}: cannot listen there ({err.strerror or err})") from None
    name = sock.getsockname()
    return Bound(sock, str(name[0]), int(name[1]))


def serve(app: Any, bound: Bound, ready: Callable[[str], None]) -> str | None:
    """Serve ``app`` on ``bound`` until SIGINT/SIGTERM; ``ready(url)`` once it accepts connections.
    Returns the name of the signal that stopped it (None if the server stopped by itself)."""
    import uvicorn

    config = uvicorn.Config(
        app, log_config=None, log_level="warning", access_log=False, lifespan="off",
        timeout_graceful_shutdown=int(GRACE_S),
    )  # fmt: skip
    server = uvicorn.Server(config)
    failure: list[BaseException] = []

    def run() -> None:
        try:
            asyncio.run(server.serve(sockets=[bound.sock]))
        except BaseException as err:  # uvicorn exits (SystemExit) when its startup fails
            failure.append(err)

    thread = threading.Thread(target=run, name="progport-serve", daemon=True)
    thread.start()
    try:
        while thread.is_alive() and not server.started:
            thread.join(0.02)
        if not server.started:
            raise DataError(f"the server on {bound.url} stopped before it started ({_reason(failure)})")
        ready(bound.url)
        while thread.is_alive():
            thread.join(0.5)
    except KeyboardInterrupt as err:
        server.should_exit = True
        try:
            thread.join(GRACE_S + 2.0)
        except KeyboardInterrupt:  # a second signal: stop now
            server.force_exit = True
            thread.join(2.0)
        from progport.signals import Terminated

        return "SIGTERM" if isinstance(err, Terminated) else "SIGINT"
    finally:
        bound.sock.close()
    if failure:
        raise DataError(f"the server on {bound.url} stopped: {_reason(failure)}")
    return None


def _reason(failure: list[BaseException]) -> str:
    if not failure:
        return "see the messages above"
    err = failure[0]
    return f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
