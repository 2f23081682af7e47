"""Where a Ray cluster is, checked before any work: `ray.init` retries a dead address for minutes."""

from __future__ import annotations

import socket

RAY_CONNECT_TIMEOUT_S = 3.0


def ray_address_problem(address: str) -> str | None:
    """Why `address` cannot be a Ray cluster's (None when it may be): "auto" (a cluster this machine belongs to) or
    [ray://]HOST:PORT with something listening there.  Checked before any work, because `ray.init` retries a dead
    address for minutes."""
    if address == "auto":
        return None
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        return "expected HOST:PORT, ray://HOST:PORT or auto"
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        return f"no Ray cluster answers there ({exc.strerror or exc})"
    return None
