"""The DDS environment ``bow-cloth`` and the tests run with: the shipped Fast DDS profile, the user's own first."""
import os
import xml.etree.ElementTree as ET

from bow_cloth_bringup.middleware import PROFILE_VARIABLE, prepare_environment

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_shipped_profile_sets_a_short_heartbeat_for_every_writer():
    env = {}
    prepare_environment(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    root = ET.parse(env[PROFILE_VARIABLE]).getroot()
    (writer,) = root.findall("f:data_writer", NS)
    assert writer.get("is_default_profile") == "true"  # the profile every writer gets without naming it
    period = writer.find("f:times/f:heartbeatPeriod", NS)
    seconds = int(period.find("f:sec", NS).text) + 1e-9 * int(period.find("f:nanosec", NS).text)
    assert seconds == 0.1


def test_a_users_own_settings_win():
    env = {PROFILE_VARIABLE: "/etc/my_fastdds.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    prepare_environment(env)
    assert env[PROFILE_VARIABLE] == "/etc/my_fastdds.xml" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def test_this_test_process_and_its_children_run_with_it():
    expected = {}
    prepare_environment(expected)
    assert os.environ[PROFILE_VARIABLE] == expected[PROFILE_VARIABLE]
