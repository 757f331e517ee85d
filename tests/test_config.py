"""Every YAML file in config/ loads into its node, the way `--params-file` gives it."""
from __future__ import annotations

from pathlib import Path

import pytest
import rclpy
import yaml
from conftest import make_context

from bow_cloth_control.resources import CONTROLLER_PROFILES, PROFILE_NODES, config_dir, node_config
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_cloth_perception.hand_extraction_node import HandExtraction
from bow_cloth_planner.lookup_node import PoseLookup
from bow_robot_bridge.arms_node import ArmsBridge
from bow_robot_bridge.commanded_odom_node import CommandedOdom
from bow_robot_bridge.kinect_node import KinectBridge
from bow_sim_bridge.fake_bow_node import FakeBow

# node name in a YAML file -> the node class that reads it
NODES = {"fake_bow": FakeBow, "hand_extraction": HandExtraction, "task_controller": TaskControllerNode,
         "wholebody_qp": WholeBodyQpNode, "pose_lookup": PoseLookup, "baxter_arms": ArmsBridge, "kinect": KinectBridge,
         "commanded_odom": CommandedOdom}
FILES = sorted(config_dir().glob("*.yaml"))  # every node's own: its declared defaults (the "ours" profile)
PROFILE_FILES = sorted(config_dir().glob("*/*.yaml"))  # another controller profile's (config/paper/)


def test_there_are_config_files():
    assert FILES


@pytest.mark.parametrize("path", FILES + PROFILE_FILES, ids=lambda p: str(p.relative_to(config_dir())))
def test_yaml_loads_into_its_node(path: Path, ros_domain):
    content = yaml.safe_load(path.read_text())
    for node_name, body in content.items():
        assert node_name in NODES, f"{path.name}: no node named '{node_name}'"
        params = body["ros__parameters"]
        ctx = make_context(ros_domain, args=["--ros-args", "--params-file", str(path)])
        try:
            node = NODES[node_name](context=ctx, **({"autostart": False} if node_name == "fake_bow" else {}))
            try:
                for name, value in params.items():
                    assert node.has_parameter(name), f"{path.name}: '{name}' is not a parameter of {node_name}"
                    got = node.get_parameter(name).value
                    assert (list(got) if isinstance(value, list) else got) == value, name
            finally:
                node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("module,node", [("bow_sim_bridge.fake_bow_node", "fake_bow"),
                                         ("bow_cloth_perception.hand_extraction_node", "hand_extraction"),
                                         ("bow_cloth_control.task_controller_node", "task_controller"),
                                         ("bow_cloth_control.wholebody_qp_node", "wholebody_qp"),
                                         ("bow_cloth_planner.lookup_node", "pose_lookup"),
                                         ("bow_robot_bridge.arms_node", "baxter_arms"),
                                         ("bow_robot_bridge.kinect_node", "kinect"),
                                         ("bow_robot_bridge.commanded_odom_node", "commanded_odom")])
def test_yaml_covers_every_parameter(module, node):
    import importlib
    schema = importlib.import_module(module).SCHEMA
    params = yaml.safe_load((config_dir() / f"{node}.yaml").read_text())[node]["ros__parameters"]
    assert set(params) - {"use_sim_time"} == {p.name for p in schema}


@pytest.mark.parametrize("path", PROFILE_FILES, ids=lambda p: str(p.relative_to(config_dir())))
def test_a_profile_sets_every_parameter_and_changes_only_the_controller_terms(path: Path):
    """A profile's file is complete (``ros2 run ... --params-file`` gives the whole profile) and differs from the
    node's own file only where the paper's controller has no term of ours (docs/control.md says which)."""
    node = path.stem
    assert path.parent.name in CONTROLLER_PROFILES and node in PROFILE_NODES
    profile = yaml.safe_load(path.read_text())[node]["ros__parameters"]
    ours = yaml.safe_load(node_config(node).read_text())[node]["ros__parameters"]
    assert set(profile) == set(ours)
    differ = {k: profile[k] for k in ours if profile[k] != ours[k]}
    assert differ == PAPER_DIFFERS[node]


# what eqs. 5-11 as written leave out: feed-forward, the give-up latch (eq. 5), the predictive layer; the arm-effort
# weight, the posture target, the line-of-sight rows, the base plan, eq. 7 as a cost, the person rows (eqs. 10-11)
PAPER_DIFFERS = {"task_controller": {"feed_forward": False, "give_up": False, "predict": False},
                 "wholebody_qp": {"weight_arm_effort": 0.0, "posture_gain": 0.0, "sight_clearance": 0.0,
                                  "weight_base_plan": 0.0, "weight_gripper_orientation": 0.0, "person_keep_out": 0.0,
                                  "person_clearance": 0.0}}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_node_defaults_are_the_shipped_yaml(path: Path, ros_domain):
    """``ros2 run`` without ``--params-file`` behaves as the shipped file (and the docs) say."""
    content = yaml.safe_load(path.read_text())
    for node_name, body in content.items():
        ctx = make_context(ros_domain)
        try:
            node = NODES[node_name](context=ctx, **({"autostart": False} if node_name == "fake_bow" else {}))
            try:
                differ = {}
                for name, value in body["ros__parameters"].items():
                    if name == "use_sim_time":  # rclpy's own, false as on the robot; the files are the sim's
                        continue
                    got = node.get_parameter(name).value
                    got = list(got) if isinstance(value, list) else got
                    if got != value:
                        differ[name] = (got, value)
                assert not differ, f"{node_name}: declared default != {path.name}: {differ}"
            finally:
                node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)


def test_every_shipped_file_is_installed_under_its_package(monkeypatch):
    """Without a checkout each file is found in <prefix>/share/<package>/config (as installed by the wheel's
    shared-data, which lists the same owners)."""
    import tomllib

    from bow_cloth_control import resources

    shared = tomllib.loads((resources.config_dir().parent / "pyproject.toml").read_text())
    shared = shared["tool"]["hatch"]["build"]["targets"]["wheel"]["shared-data"]
    shipped = {str(p.relative_to(resources.config_dir())) for p in resources.config_dir().rglob("*")
               if p.suffix in (".yaml", ".json", ".urdf", ".xml")}
    assert shipped == set(resources.OWNERS)
    for name, package in resources.OWNERS.items():
        assert shared[f"config/{name}"] == f"share/{package}/config/{name}"
    monkeypatch.setattr(resources, "_SOURCE_CONFIG", Path("/nonexistent/config"))
    for name, package in resources.OWNERS.items():
        found = resources.config_file(name)
        assert found == resources.installed_config_dir(package) / name and found.is_file(), name
    with pytest.raises(FileNotFoundError, match="no source checkout"):
        resources.config_dir()


@pytest.mark.parametrize("profile", CONTROLLER_PROFILES)
def test_a_run_gives_the_controllers_their_profiles_files(profile):
    """``bow-cloth run --controller PROFILE``: the controllers get that profile's file (with what every run sets
    on top), every other node its own file; --no-feed-forward turns feed-forward off in either."""
    from bow_cloth_bringup.graph import node_parameters
    from bow_cloth_bringup.run_config import RunConfig

    run_sets = {"use_sim_time", "diagnostics_period", "camera_status"}  # the fake BOW's camera has no driver
    for node in ("task_controller", "wholebody_qp", "pose_lookup", "hand_extraction"):
        path = config_dir() / (f"{profile}/{node}.yaml" if profile != "ours" and node in PROFILE_NODES
                               else f"{node}.yaml")
        shipped = yaml.safe_load(path.read_text())[node]["ros__parameters"]
        got = node_parameters(node, RunConfig(controller=profile))
        assert {k: v for k, v in got.items() if k not in run_sets} == \
            {k: v for k, v in shipped.items() if k not in run_sets}, node
    assert node_parameters("task_controller", RunConfig(controller=profile))["camera_status"] == ""
    assert node_parameters("task_controller", RunConfig(controller=profile))["feed_forward"] == (profile == "ours")
    assert node_parameters("task_controller", RunConfig(controller=profile, feed_forward=False))["feed_forward"] \
        is False
    with pytest.raises(ValueError, match="controller must be one of ours, paper"):
        RunConfig(controller="textbook")
