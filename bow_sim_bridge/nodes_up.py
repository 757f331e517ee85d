"""Which of a graph's named nodes are up: built and spinning, not merely listed.

A node is listed in the ROS graph from the first line of its constructor, while it may still load its robot
model, its compiled kernels or its tables for a second or more; a clock started then runs on without it. A
node that answers a request on its parameter service (``list_parameters``, which every rclpy node offers unless
told not to) has returned from its constructor and is being spun.
"""
from __future__ import annotations

from rcl_interfaces.srv import ListParameters
from rclpy.node import Node


class NodesUp:
    """Asks each of ``names`` (bare node names, in whatever namespace the graph lists them) for its parameter
    list once it is listed; :meth:`missing` says who has not answered yet. ``node`` must be spun meanwhile."""

    def __init__(self, node: Node, names: list[str]):
        self.node = node
        self.names = list(names)
        self.up: set[str] = set()
        self._clients: dict[str, object] = {}  # name -> service client, once the node is listed
        self._pending: dict[str, object] = {}  # name -> future of the request in flight

    def missing(self) -> list[str]:
        """The names that have not answered (sorted); sends a request to each listed one without one in flight."""
        listed = {name: ns for name, ns in self.node.get_node_names_and_namespaces()}
        for name in self.names:
            if name in self.up or name not in listed:
                continue
            future = self._pending.get(name)
            if future is not None and future.done():
                del self._pending[name]
                if future.exception() is None:
                    self.up.add(name)
                    continue
            if name not in self._clients:
                service = f"{listed[name].rstrip('/')}/{name}/list_parameters"
                self._clients[name] = self.node.create_client(ListParameters, service)
            client = self._clients[name]
            if name not in self._pending and client.service_is_ready():
                self._pending[name] = client.call_async(ListParameters.Request(depth=1))
        return sorted(set(self.names) - self.up)

    def close(self) -> None:
        """Drop the service clients (the answers are in ``up``)."""
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()
        self._pending.clear()
