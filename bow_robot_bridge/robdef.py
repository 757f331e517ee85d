"""The Robot Raconteur service definitions the lab's robot hosts serve, as far as the bridge uses them.

Written from the interfaces' public descriptions (``baxter_bow_facts.md`` §10): the members the bridge calls,
with the lab's names, types and object names, so that a client built on them connects to the lab's hosts and the
stand-ins serve the same thing. Members the bridge never calls are left out (a client's definition need not list
every member a service has: Robot Raconteur takes the service's own definition when it connects).
"""
from __future__ import annotations

BAXTER_JOINT = """\
service BaxterJoint_Interface

option version 0.4

object Baxter
property double[] joint_positions
property double[] joint_velocities
property double[] joint_torques
function void setControlMode(uint8 mode)
function void setJointCommand(string limb, double[] command)
function void setPositionModeSpeed(double speed)
end object
"""
BAXTER_JOINT_TYPE = "BaxterJoint_Interface.Baxter"

BAXTER_PERIPHERALS = """\
service BaxterPeripheral_interface

option version 0.4

object BaxterPeripherals
function void panHead(double angle)
function single getHeadPanAngle()
end object
"""
BAXTER_PERIPHERALS_TYPE = "BaxterPeripheral_interface.BaxterPeripherals"

KINECT2 = """\
service sensors.kinect2

option version 0.5

struct KinectMultiSource
    field uint8 Color
    field uint8 Depth
    field uint8 Infrared
    field uint8 Body
    field uint8 BodyIndex
    field uint8 LongExposureInfrared
end struct

struct Image
    field int32 width
    field int32 height
    field int32 channels
    field uint8[] data
end struct

struct DepthImage
    field int32 width
    field int32 height
    field int32 channels
    field uint16[] data
end struct

object Kinect
function uint8 EnableSensors(KinectMultiSource s)
function Image getCurrentColorImage()
function DepthImage getCurrentDepthImage()
end object
"""
KINECT2_TYPE = "sensors.kinect2.Kinect"

# setControlMode's modes (the host's); entering velocity mode zeroes the host's command
POSITION_MODE, VELOCITY_MODE = 0, 1
