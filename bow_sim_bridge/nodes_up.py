"""Which of a graph's named nodes are up: built and spinning, not merely listed.

A node is listed in the ROS graph from the first line of its constructor, while it may still load its robot
model, its compiled kernels or its tables for a second or more; a clock started then runs on without it. A
node that answers a request on its parameter service (``list_parameters``, which every rclpy node offers unless
told not to) has returned from its constructor and is being spun.
"""
from __future__ import annotations

import time

from rcl_interfaces.srv import ListParameters
from rclpy.node import Node

# [s] of wall time after which an unanswered request is dropped and sent again: a reply lost while discovery
# was still matching, or a node that died after it was listed and came back under its name, never answers it
RESEND_AFTER = 1.0


class NodesUp:
    """Asks each node listed under one of ``names`` (bare node names, in any namespace: one that answers in any
    of them counts) for its parameter list; :meth:`missing` says which names have not answered yet. ``node``
    must be spun meanwhile (the answers arrive through its executor)."""

    def __init__(self, node: Node, names: list[str]):
        self.node = node
        self.names = list(names)
        self.up: set[str] = set()
        self._clients: dict[tuple[str, str], object] = {}  # (namespace, name) -> its service client
        self._pending: dict[tuple[str, str], tuple] = {}  # (namespace, name) -> (future, wall time sent)

    def missing(self) -> list[str]:
        """The names none of whose nodes has answered (sorted); asks each listed node without a live request."""
        listed = {(ns, name) for name, ns in self.node.get_node_names_and_namespaces() if name in self.names}
        for key in list(self._clients):
            if key not in listed:  # gone from the graph: a new node by that name gets a new client
                self._drop(key)
        for key in sorted(listed):
            ns, name = key
            if name in self.up:
                continue
            future, sent = self._pending.get(key, (None, 0.0))
            if future is not None and future.done():
                self.up.add(name)
                continue
            if future is not None and time.monotonic() - sent > RESEND_AFTER:
                self._clients[key].remove_pending_request(future)
                future = None
                del self._pending[key]
            if key not in self._clients:
                self._clients[key] = self.node.create_client(ListParameters, f"{ns.rstrip('/')}/{name}/list_parameters")
            if future is None and self._clients[key].service_is_ready():
                self._pending[key] = (self._clients[key].call_async(ListParameters.Request(depth=1)),
                                      time.monotonic())
        return sorted(set(self.names) - self.up)

    def close(self) -> None:
        """Drop the service clients (the answers are in ``up``)."""
        for key in list(self._clients):
            self._drop(key)

    def _drop(self, key: tuple[str, str]) -> None:
        self.node.destroy_client(self._clients.pop(key))
        self._pending.pop(key, None)
