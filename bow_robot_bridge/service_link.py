"""A client's connection to one Robot Raconteur service, remade with backoff when it is lost.

The bridge's loop calls :meth:`ServiceLink.client` every tick: it returns the connected client, or ``None``
while the service is out of reach, trying again no more often than the backoff allows (0.5 s, doubling to 5 s),
so an unreachable host costs the loop one failed connect per retry, not one per tick. Any call that raises is
reported with :meth:`lost`; the link then drops the client and reconnects. One line per outage names the URL
tried and why; the next one says when it is back.
"""
from __future__ import annotations

import threading
import time
from typing import Callable

import RobotRaconteur as RR

from bow_cloth_control.node_params import Param, ParameterError

RRN = RR.RobotRaconteurNode.s
_node_lock = threading.Lock()
_client_setup = None  # the process's Robot Raconteur client node (RobotRaconteurNodeSetup), made once
_request_timeout = float("inf")  # [s] the one in force


def link_params(request_timeout: float) -> tuple:
    """The connection parameters of a bridge node: ``request_timeout`` (its default [s] per host: a camera frame
    takes longer than a joint read), ``reconnect_min`` and ``reconnect_max``."""
    return (Param("request_timeout", request_timeout, "a call the host does not answer within this fails (the link "
                  "is then remade)", "s", 0.05, 15.0),
            Param("reconnect_min", 0.5, "first wait before reconnecting to a lost host; doubles each failure", "s",
                  0.05, 60.0),
            Param("reconnect_max", 5.0, "longest wait between reconnection attempts", "s", 0.05, 600.0))


def link_backoff(params) -> tuple[float, float]:
    """(reconnect_min, reconnect_max) of a node's parameters; ParameterError if the first is above the second."""
    if params.reconnect_min > params.reconnect_max:
        raise ParameterError(f"parameter 'reconnect_min' = {params.reconnect_min}: cannot be above reconnect_max "
                             f"({params.reconnect_max})")
    return params.reconnect_min, params.reconnect_max


def ensure_client_node(request_timeout: float | None = None) -> None:
    """Start this process's Robot Raconteur client node once; ``request_timeout`` [s] bounds every call and
    connection (a host that hangs must not hold the bridge's loop for RR's default 15 s). The timeout belongs to
    the process's one node: with several bridge nodes in one process, the smallest asked for holds for all."""
    global _client_setup, _request_timeout
    with _node_lock:
        if _client_setup is None:
            # TCP only: no local transport, and no listening for nodes announced on the network (URLs name the hosts)
            _client_setup = RR.RobotRaconteurNodeSetup(None, 0, RR.RobotRaconteurNodeSetupFlags_ENABLE_TCP_TRANSPORT)
        if request_timeout is not None and request_timeout < _request_timeout:
            _request_timeout = request_timeout
            ms = int(round(request_timeout * 1000))
            # the properties RequestTimeout and DefaultConnectTimeout pass a float where the library takes an int
            RRN._SetRequestTimeout(ms)
            _client_setup.tcp_transport._SetDefaultConnectTimeout(ms)


def register_service_types(*definitions: str) -> None:
    """Register service definition texts with this process's node, each once."""
    with _node_lock:
        for text in definitions:
            name = text.split("service", 1)[1].split()[0]
            if name not in RRN.GetRegisteredServiceTypes():
                RRN.RegisterServiceType(text)


class ServiceLink:
    """One service by URL; ``definitions`` are the service definition texts its client needs."""

    def __init__(self, url: str, definitions: tuple[str, ...], what: str, log: Callable[[str], None],
                 backoff: tuple[float, float] = (0.5, 5.0), on_connect: Callable[[object], None] | None = None):
        self.url, self.what, self._log = url, what, log
        self._backoff_min, self._backoff_max = backoff
        self._backoff = self._backoff_min
        self._on_connect = on_connect
        self._client = None
        self._retry_at = 0.0
        self.error = "not connected yet"  # why the link is down ("" while connected)
        self.connects = 0  # successful connections (the first, then each reconnection)
        self.failures = 0  # failed connection attempts and lost calls
        self._said_down = False
        ensure_client_node()
        register_service_types(*definitions)

    @property
    def connected(self) -> bool:
        return self._client is not None

    @property
    def current(self):
        """The connected client, or ``None``, without trying to connect."""
        return self._client

    def client(self):
        """The connected client, or ``None`` (a connection is tried if the backoff has run out)."""
        if self._client is not None:
            return self._client
        now = time.monotonic()
        if now < self._retry_at:
            return None
        client = None
        try:
            client = RRN.ConnectService(self.url)
            if self._on_connect is not None:
                self._on_connect(client)
        except Exception as err:  # noqa: BLE001 - RR raises its own exception types for every kind of failure
            _disconnect(client)  # connected, but its set-up failed: not kept half-made
            self._down(f"cannot reach the {self.what} service at {self.url}: {_reason(err)}")
            return None
        self._client, self.error, self._backoff = client, "", self._backoff_min
        self.connects += 1
        self._log(f"{self.what} service connected at {self.url}" + (" (again)" if self.connects > 1 else ""))
        self._said_down = False
        return client

    def lost(self, err: Exception) -> None:
        """A call on the client raised: drop it; the first reconnection is tried at once (a host that keeps its
        last command must hear from us again soon), later ones after the backoff."""
        was_connected = self._client is not None
        self.error = f"lost the {self.what} service at {self.url}: {_reason(err)}"  # before it reads as down
        client, self._client = self._client, None
        self._down(self.error)
        if was_connected:
            self._retry_at = time.monotonic()
        _disconnect(client)

    def _down(self, why: str) -> None:
        self.error = why
        self.failures += 1
        if not self._said_down:  # one line per outage; diagnostics carry the rest
            self._log(f"{why}; retrying every {self._backoff_min:g}-{self._backoff_max:g} s")
            self._said_down = True
        self._retry_at = time.monotonic() + self._backoff
        self._backoff = min(2.0 * self._backoff, self._backoff_max)

    def close(self) -> None:
        client, self._client = self._client, None
        _disconnect(client)


def _disconnect(client) -> None:
    """Let a client go without waiting: RR's blocking DisconnectService hung (for good, in 1 of ~3 trials) on a
    client whose service had closed."""
    if client is None:
        return
    try:
        RRN.AsyncDisconnectService(client, lambda *_: None)
    except Exception:  # noqa: BLE001 - a stub already closed says so; it is gone either way
        pass


def _reason(err: Exception) -> str:
    text = str(err).replace("RobotRaconteur.", "")
    return text.splitlines()[0] if text else type(err).__name__
