"""Where the commands write: a run's folder for any path argument, and no tracked file touched by default."""
from __future__ import annotations

import os

import pytest

from bow_cloth_bringup.cli import RUN_NODES, parameter_overrides, parser, run_output_dir
from bow_cloth_bringup.graph import node_names
from bow_cloth_bringup.run_config import PATH_NAMES, RunConfig
from bow_cloth_planner.build_lookup import output_path


@pytest.mark.parametrize("path,out,every,expected", [
    ("backwards_turn", None, False, "results/backwards_turn"),
    ("paths/my_walk.yaml", None, False, "results/run/my_walk"),
    ("/tmp/elsewhere/my_walk.yaml", None, False, "results/run/my_walk"),  # was the YAML file itself
    ("../my_walk.yaml", None, False, "results/run/my_walk"),
    ("/tmp/elsewhere/my_walk.yaml", "/tmp/out", False, "/tmp/out"),
    ("backwards_turn", "runs/today", False, "runs/today"),
    ("forward_park", "runs/today", True, "runs/today/forward_park"),
    ("forward_park", None, True, "results/forward_park"),
])
def test_a_run_writes_to_a_folder_named_after_its_path(path, out, every, expected):
    got = run_output_dir(path, out, every, PATH_NAMES)
    assert os.path.normpath(got) == os.path.normpath(expected)
    assert not got.endswith(".yaml")


@pytest.mark.parametrize("argv,dest,default", [
    (["results"], "out", "results/results.md"),
    (["faults"], "doc", "results/reliability.md"),
])
def test_generated_pages_go_to_results_unless_asked(argv, dest, default):
    args = parser().parse_args(argv)
    assert getattr(args, dest) == default and not args.update_docs
    assert parser().parse_args(argv + ["--update-docs"]).update_docs
    with pytest.raises(SystemExit):  # one or the other
        parser().parse_args(argv + ["--update-docs", f"--{dest}", "x.md"])


def test_build_lookup_writes_the_shipped_table_only_when_asked():
    assert output_path(parser().parse_args(["build-lookup"])).as_posix() == "results/pose_lookup.json"
    assert output_path(parser().parse_args(["build-lookup", "--out", "t.json"])).as_posix() == "t.json"
    shipped = output_path(parser().parse_args(["build-lookup", "--update-shipped"]))
    assert shipped.name == "pose_lookup.json" and shipped.parent.name == "config"


def test_set_takes_node_parameters_of_their_shipped_type():
    got = parameter_overrides(["wholebody_qp.person_keep_out=1", "task_controller.predict=false",
                               "task_controller.camera_status='kinect: other'"], RUN_NODES)
    assert got == {"wholebody_qp": {"person_keep_out": 1.0}, "task_controller": {"predict": False,
                                                                                "camera_status": "kinect: other"}}
    assert isinstance(got["wholebody_qp"]["person_keep_out"], float)  # as the file's 0.0: ROS would refuse an int
    assert parameter_overrides(["wholebody_qp.weight_gripper_orientation=1e-3"], RUN_NODES, "paper") == {
        "wholebody_qp": {"weight_gripper_orientation": 0.001}}  # YAML 1.1 reads 1e-3 as text
    assert parameter_overrides(None, RUN_NODES) == {}


@pytest.mark.parametrize("item, says", [("wholebody_qp.person_keep_out", "NODE.PARAM=VALUE"),
                                        ("person_keep_out=1.0", "NODE.PARAM=VALUE"),
                                        ("nobody.x=1", "no node 'nobody'"),
                                        ("wholebody_qp.nothing=1", "'nothing' is not in wholebody_qp's"),
                                        ("wholebody_qp.person_keep_out=far", "takes a float"),
                                        ("task_controller.predict=1", "takes a bool"),
                                        ("ground_truth_hands.rate=30.0", "no parameter file")])
def test_set_refuses_what_no_node_takes(item, says):
    with pytest.raises(ValueError, match=says):
        parameter_overrides([item], RUN_NODES)


def test_set_names_every_node_a_run_can_start():
    started = set(node_names(RunConfig())) | set(node_names(RunConfig(perception="ground_truth")))
    assert started == set(RUN_NODES)
