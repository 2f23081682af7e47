"""Live view: the recorder's channels served over the Foxglove WebSocket protocol (foxglove-sdk's server), so
Foxglove (Open connection -> Foxglove WebSocket -> ws://HOST:PORT) watches a run while it goes on.

The server shares the recorder's `foxglove.Context`, so it streams exactly the channels a log holds.  It counts
subscriptions: while nobody subscribes, a live-only run builds no messages at all and a recorded one defers them to
the episode end as usual; while a client watches, every message goes out as it happens.  A new subscription asks
the recorder to send the map, the scene and the sensor frames again, so a client that connects mid-run sees the
whole world at once.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import foxglove

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


@dataclass(frozen=True)
class Address:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    def __str__(self) -> str:
        return f"ws://{self.host}:{self.port}"


def parse_address(text: str) -> Address:
    """"HOST:PORT", ":PORT", "PORT" or "HOST" (port 8765); port 0 lets the system choose a free one."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = (text, "") if not text.isdigit() else ("", text)
    host = host.strip("[]") or DEFAULT_HOST
    if not port_text:
        return Address(host, DEFAULT_PORT)
    if not port_text.isdigit() or int(port_text) > 65535:
        raise ValueError(f"expected HOST:PORT with a port 0..65535, got {text!r}")
    return Address(host, int(port_text))


class _Subscriptions:
    """foxglove-sdk `ServerListener`: counts subscriptions (the server calls it from its own thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.count = 0
        self.new = threading.Event()

    def on_subscribe(self, client: object, channel: object) -> None:
        with self._lock:
            self.count += 1
        self.new.set()

    def on_unsubscribe(self, client: object, channel: object) -> None:
        with self._lock:
            self.count = max(0, self.count - 1)


class LiveServer:
    """A Foxglove WebSocket server on `address` for one recorder's context; `stop()` ends it."""

    def __init__(self, address: Address, context: foxglove.Context) -> None:
        self._subscriptions = _Subscriptions()
        try:
            self._server = foxglove.start_server(name="agv-mujoco", host=address.host, port=address.port,
                                                 server_listener=self._subscriptions, context=context)
        except RuntimeError as exc:  # address in use, bad host: the SDK raises a RuntimeError naming it
            raise ValueError(f"--live {address.host}:{address.port}: cannot serve there ({exc})") from None
        self.address = Address(address.host, self._server.port)

    @property
    def watched(self) -> bool:
        """True while any client subscribes to any channel."""
        return self._subscriptions.count > 0

    def take_new_subscription(self) -> bool:
        """True once after each new subscription (the recorder then re-sends the world)."""
        if self._subscriptions.new.is_set():
            self._subscriptions.new.clear()
            return True
        return False

    def stop(self) -> None:
        self._server.stop()
