"""NodesUp (bow_sim_bridge/nodes_up.py), which the fake BOW's wait_for_nodes uses: a node is up once it answers
its parameter service, in whatever namespace; listed but not spun is not up; a node that died before answering
and came back under its name is asked again."""
from conftest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from bow_sim_bridge import nodes_up
from bow_sim_bridge.nodes_up import NodesUp


def _graph(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    watcher = Node("watcher", context=ros_context)
    ex.add_node(watcher)
    return ex, watcher


def test_up_is_answering_in_any_namespace_not_being_listed(ros_context):
    ex, watcher = _graph(ros_context)
    spun = Node("spun", namespace="/robot", context=ros_context)
    listed = Node("listed", context=ros_context)  # never spun: as if still in its constructor
    ex.add_node(spun)
    up = NodesUp(watcher, ["spun", "listed", "absent"])
    try:
        assert spin_until(ex, lambda: up.missing() == ["absent", "listed"], 10.0)
        assert spin_until(ex, lambda: "listed" in watcher.get_node_names(), 5.0)
        spin_until(ex, lambda: False, 1.0)
        assert up.missing() == ["absent", "listed"]
        ex.add_node(listed)
        assert spin_until(ex, lambda: up.missing() == ["absent"], 10.0)
    finally:
        up.close()
        for n in (spun, listed, watcher):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


def test_a_node_that_died_unanswered_is_asked_again_when_it_is_back(ros_context, monkeypatch):
    monkeypatch.setattr(nodes_up, "RESEND_AFTER", 0.3)
    ex, watcher = _graph(ros_context)
    up = NodesUp(watcher, ["comeback"])
    first = Node("comeback", context=ros_context)  # listed, asked, never spun
    nodes = [first]
    try:
        assert spin_until(ex, lambda: up.missing() == ["comeback"] and up._pending, 10.0)
        first.destroy_node()
        nodes = [Node("comeback", context=ros_context)]
        ex.add_node(nodes[0])
        assert spin_until(ex, lambda: up.missing() == [], 10.0)
    finally:
        up.close()
        for n in (*nodes, watcher):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
