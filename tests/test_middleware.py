"""The DDS environment ``bow-cloth`` and the tests run with: the shipped Fast DDS profile, the user's own first."""
import ast
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

from conftest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from bow_cloth_bringup.middleware import PROFILE_VARIABLE, prepare_environment

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
LEASE_S = 5.0  # [s] the shipped profiles' participant lease (Fast DDS's default: 20 s)


def _seconds(element) -> float:
    return int(element.find("f:sec", NS).text) + 1e-9 * int(element.find("f:nanosec", NS).text)


def test_the_shipped_profiles_set_a_short_heartbeat_and_lease():
    for discovery_range in ("LOCALHOST", "SUBNET"):
        env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": discovery_range}
        prepare_environment(env)
        root = ET.parse(env[PROFILE_VARIABLE]).getroot()
        (writer,) = root.findall("f:data_writer", NS)
        (participant,) = root.findall("f:participant", NS)
        # the profiles every writer and participant get without naming them
        assert writer.get("is_default_profile") == "true" and participant.get("is_default_profile") == "true"
        assert _seconds(writer.find("f:times/f:heartbeatPeriod", NS)) == 0.1
        discovery = participant.find("f:rtps/f:builtin/f:discovery_config", NS)
        assert _seconds(discovery.find("f:leaseDuration", NS)) == LEASE_S
        assert _seconds(discovery.find("f:leaseAnnouncement", NS)) == 1.0
        # user data on loopback only where discovery is: other computers' readers could not reach 127.0.0.1
        addresses = [a.text for a in participant.iterfind(
            "f:rtps/f:defaultUnicastLocatorList/f:locator/f:udpv4/f:address", NS)]
        assert addresses == (["127.0.0.1"] if discovery_range == "LOCALHOST" else [])


def test_a_users_own_settings_win():
    env = {PROFILE_VARIABLE: "/etc/my_fastdds.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    prepare_environment(env)
    assert env[PROFILE_VARIABLE] == "/etc/my_fastdds.xml" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    env = {}
    prepare_environment(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env[PROFILE_VARIABLE].endswith("/fastdds.xml")
    # static peers are other computers: their readers could not reach loopback-only user data
    env = {"ROS_STATIC_PEERS": "192.168.0.7"}
    prepare_environment(env)
    assert env[PROFILE_VARIABLE].endswith("/fastdds_network.xml")


def test_this_test_process_and_its_children_run_with_it():
    expected = {}
    prepare_environment(expected)
    assert os.environ[PROFILE_VARIABLE] == expected[PROFILE_VARIABLE]


READER = """
import rclpy, sys
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("doomed_reader")
node.create_subscription(String, "/lease_probe", lambda m: None, 10)
print("up", flush=True)
rclpy.spin(node)
"""


def test_a_killed_process_leaves_the_graph_when_its_lease_runs_out(ros_context):
    # a process killed without leaving stays matched until its participant's lease runs out: ~20 s with Fast
    # DDS's default, during which every writer goes on sending to its readers
    node = Node("lease_writer", context=ros_context)
    pub = node.create_publisher(String, "/lease_probe", 10)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    reader = subprocess.Popen([sys.executable, "-c", READER], stdout=subprocess.PIPE, text=True)
    try:
        assert reader.stdout.readline().strip() == "up"
        assert spin_until(ex, lambda: pub.get_subscription_count() == 1, 15.0)
        reader.kill()
        reader.wait()
        t0 = time.monotonic()
        assert spin_until(ex, lambda: pub.get_subscription_count() == 0, LEASE_S + 4.0)
        assert time.monotonic() - t0 > 0.5 * LEASE_S  # gone by its lease, not by a goodbye it never sent
    finally:
        reader.kill()
        ex.shutdown()
        node.destroy_node()


SHM_PORTS = """
import rclpy, time
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("shm_probe")
node.create_subscription(String, "/shm_probe", lambda m: None, 10)
node.create_publisher(String, "/shm_probe", 10)
time.sleep(1.0)
print([line.split()[-1] for line in open("/proc/self/maps") if "/dev/shm/" in line])
"""


def test_no_participant_listens_on_shared_memory(ros_domain):
    # rmw_fastrtps adds a shared-memory transport on LOCALHOST; with the profile's loopback locators nothing is
    # sent to it, so no process opens a shared-memory port to listen on (Fast DDS's /dev/shm/fastrtps_port<N>)
    out = subprocess.run([sys.executable, "-c", SHM_PORTS], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    mapped = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    assert any("fastrtps_" in m for m in mapped), mapped  # the transport is there: its own segment is mapped
    assert not [m for m in mapped if "fastrtps_port" in m], mapped
