"""Where the shipped configuration (``config/``: URDF, per-node YAML) lives.

In a source checkout (``pip install -e .``) that is the repository's ``config/`` folder, so edits are
live; in an installed prefix it is ``<prefix>/share/bow_cloth/config`` (hatchling ``shared-data``).
"""
from __future__ import annotations

import sys
from pathlib import Path

_SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"
_MARKER = "bow.urdf"


def config_dir() -> Path:
    """The folder holding ``bow.urdf`` and the per-node YAML files."""
    for candidate in (_SOURCE_CONFIG, Path(sys.prefix) / "share" / "bow_cloth" / "config"):
        if (candidate / _MARKER).is_file():
            return candidate
    raise FileNotFoundError(f"bow-cloth config not found in {_SOURCE_CONFIG} or {sys.prefix}/share/bow_cloth/config; "
                            "reinstall with `pip install .`")


def config_file(name: str) -> Path:
    """A file in :func:`config_dir`; raises ``FileNotFoundError`` naming the path when it is missing."""
    path = config_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} does not exist")
    return path


def urdf_path() -> Path:
    """The BOW URDF, the one kinematic model every node and the fake BOW load."""
    return config_file("bow.urdf")
