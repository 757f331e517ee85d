"""The DDS environment every bow-cloth process runs with: discovery on loopback, the ament prefix, and the
shipped Fast DDS profile: ``config/fastdds.xml`` on one computer (user data over loopback UDP rather than shared
memory, reliable writers' heartbeat every 0.1 s instead of 3 s, a participant's lease 5 s instead of 20 s), or
``config/fastdds_network.xml`` (the last two alone) when the discovery range reaches other computers."""
from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

from bow_cloth_control.resources import config_file

PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"  # the name Fast DDS 2.x (Jazzy's) reads


def prepare_environment(env: MutableMapping[str, str] = os.environ) -> None:
    """Fill in what the README exports, and the Fast DDS profile, where ``env`` does not say otherwise (a
    user's own profile or discovery range wins). Must run before the process's first ROS context: Fast DDS
    reads the profile when its first participant is made."""
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    name = profile_name(env["ROS_AUTOMATIC_DISCOVERY_RANGE"], env.get("ROS_STATIC_PEERS", ""))
    env.setdefault(PROFILE_VARIABLE, str(config_file(name)))


def profile_name(discovery_range: str, static_peers: str = "") -> str:
    """The shipped profile for a ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and ``ROS_STATIC_PEERS``: loopback-only user data
    where every participant is on this computer; where other computers take part (another range, or static peers,
    which LOCALHOST also reaches), readers must announce addresses the others can reach."""
    alone = discovery_range == "LOCALHOST" and not static_peers.strip()
    return "fastdds.xml" if alone else "fastdds_network.xml"
