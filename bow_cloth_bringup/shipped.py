"""The nodes' shipped parameter files (``config/<node>.yaml``), read as the nodes' declared defaults."""
from __future__ import annotations

import yaml

from bow_cloth_control.resources import node_config


def shipped_parameters(node: str, profile: str = "ours") -> dict:
    """``node``'s ``ros__parameters`` from its shipped file in the controller ``profile`` (a copy); raises
    ``FileNotFoundError`` for a node without one."""
    values = yaml.safe_load(node_config(node, profile).read_text())[node]["ros__parameters"]
    return dict(values or {})
