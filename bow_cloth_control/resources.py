"""Where the shipped configuration lives: the URDF, each node's YAML, the pose table, the Foxglove layout, the
Fast DDS profile.

Each file belongs to the package that reads it and is installed, as ROS packages install theirs, under
``<prefix>/share/<package>/config/`` (found through the ament index, as ``ros2 run`` finds executables). In a
source checkout (``pip install -e .``) the repository's ``config/`` folder comes first, so edits are live.
"""
from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

_SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"

# file -> the package that installs it (pyproject.toml's shared-data says the same)
OWNERS = {
    "bow.urdf": "bow_cloth_control",
    "task_controller.yaml": "bow_cloth_control",
    "wholebody_qp.yaml": "bow_cloth_control",
    "edge_reach.json": "bow_cloth_control",
    "paper/task_controller.yaml": "bow_cloth_control",
    "paper/wholebody_qp.yaml": "bow_cloth_control",
    "hand_extraction.yaml": "bow_cloth_perception",
    "pose_lookup.yaml": "bow_cloth_planner",
    "pose_lookup.json": "bow_cloth_planner",
    "fake_bow.yaml": "bow_sim_bridge",
    "baxter_arms.yaml": "bow_robot_bridge",
    "kinect.yaml": "bow_robot_bridge",
    "commanded_odom.yaml": "bow_robot_bridge",
    "foxglove_layout.json": "bow_cloth_bringup",
    "fastdds.xml": "bow_cloth_bringup",
    "fastdds_network.xml": "bow_cloth_bringup",
}



def installed_config_dir(package: str) -> Path:
    """``<prefix>/share/<package>/config`` of an installed package."""
    return Path(get_package_share_directory(package)) / "config"


def config_file(name: str) -> Path:
    """A shipped file: the checkout's ``config/<name>``, else its package's installed one; raises
    ``FileNotFoundError`` naming where it looked."""
    looked = [_SOURCE_CONFIG / name]
    if name in OWNERS:
        try:
            looked.append(installed_config_dir(OWNERS[name]) / name)
        except PackageNotFoundError:
            pass
    for path in looked:
        if path.is_file():
            return path
    raise FileNotFoundError(f"config file {name} not found in {', '.join(map(str, looked))}; "
                            "reinstall with `pip install .` (and set AMENT_PREFIX_PATH to the prefix)")


# the controller profiles: "ours" is every node's own file (its declared defaults); "paper" replaces the two
# controllers' files with eqs. 5-11 as written (config/paper/)
CONTROLLER_PROFILES = ("ours", "paper")
PROFILE_NODES = ("task_controller", "wholebody_qp")


def node_config(node: str, profile: str = "ours") -> Path:
    """The shipped parameter file of ``node`` (``<node>.yaml``) in the controller ``profile``."""
    if profile not in CONTROLLER_PROFILES:
        raise ValueError(f"controller profile must be one of {', '.join(CONTROLLER_PROFILES)}, not {profile!r}")
    if profile != "ours" and node in PROFILE_NODES:
        return config_file(f"{profile}/{node}.yaml")
    return config_file(f"{node}.yaml")


def urdf_path() -> Path:
    """The BOW URDF, the one kinematic model every node and the fake BOW load."""
    return config_file("bow.urdf")


def pose_table_path() -> Path:
    """The shipped pose lookup table."""
    return config_file("pose_lookup.json")


def config_dir() -> Path:
    """The checkout's ``config/`` folder, every shipped file side by side (the tests read it; an installed
    prefix has none: use :func:`config_file`)."""
    if not (_SOURCE_CONFIG / "bow.urdf").is_file():
        raise FileNotFoundError(f"{_SOURCE_CONFIG}: no source checkout here; the installed files are under "
                                "<prefix>/share/<package>/config")
    return _SOURCE_CONFIG
