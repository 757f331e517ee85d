"""The interface contract: one definition in code, the same in docs/interfaces.md."""
from pathlib import Path

import pytest

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io

DOC = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"


def test_joint_order_is_baxters():
    assert bow.ARM_JOINTS[:7] == ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")
    assert bow.ARM_JOINTS[7:] == tuple(n.replace("left", "right") for n in bow.ARM_JOINTS[:7])
    assert bow.JOINT_STATE_NAMES == bow.ARM_JOINTS + ("head_pan",)


@pytest.mark.parametrize("topic", bow.TOPICS, ids=lambda t: t.name)
def test_every_topic_resolves_and_is_documented(topic):
    cls = ros_io.msg_class(topic)
    assert f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}" == topic.msg_type
    assert ros_io.qos(topic).depth >= 1
    doc = DOC.read_text()
    assert f"`{topic.name}`" in doc, f"{topic.name} missing from docs/interfaces.md"
    assert topic.msg_type.replace("/msg/", "/") in doc, f"{topic.msg_type} missing from docs/interfaces.md"


def test_documented_topics_are_all_in_the_contract():
    import re
    documented = set(re.findall(r"^\| `(/[a-z_/]+)`", DOC.read_text(), flags=re.M))
    assert documented == {t.name for t in bow.TOPICS}
