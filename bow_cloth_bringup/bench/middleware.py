"""`bow-cloth bench killed-reader`: does a SIGKILLed image reader stall image delivery to the others?

Three processes of the fake BOW's traffic without the simulation: a publisher of a colour and a depth image
(320 x 240, rgb8 and 32FC1: 537 KB a frame) and their camera info at 15 Hz with a 240-Hz clock and 120-Hz joint
states; a recorder of all of it; and a reader of the images that is SIGKILLed 0.2-1.2 s after its first image,
then started again, ``kills`` times. Over Fast DDS's shared memory some kills left the recorder a quarter of the
images for seconds or the new reader none (``docs/performance.md``); with the shipped profile's loopback UDP, none.
Each child runs with this process's environment (its ROS domain, its Fast DDS profile).
"""
from __future__ import annotations

import os
import random
import signal
import statistics
import subprocess
import sys
import threading
import time

import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from bow_cloth_control import interface as bow
from bow_cloth_control.ros_io import qos, recorder_qos

WIDTH, HEIGHT = 320, 240
CAMERA_RATE, CLOCK_RATE = 15.0, 240.0  # [Hz]
FIRST_IMAGE_WAIT = 8.0  # [s] of wall time a new reader may take for its first image before it counts as starved
DELIVERED = 0.8  # the recorder got fewer images than this share of the camera infos after a kill: stalled


def _publisher() -> None:
    rclpy.init()
    node = rclpy.create_node("killed_reader_publisher")
    color, depth = (node.create_publisher(Image, f"/bench{t.name}", qos(t)) for t in (bow.COLOR_IMAGE, bow.DEPTH_IMAGE))
    info = node.create_publisher(CameraInfo, f"/bench{bow.COLOR_INFO.name}", qos(bow.COLOR_INFO))
    clock = node.create_publisher(Clock, f"/bench{bow.CLOCK.name}", qos(bow.CLOCK))
    joints = node.create_publisher(JointState, f"/bench{bow.JOINT_STATES.name}", qos(bow.JOINT_STATES))
    frames = [(color, bytes(WIDTH * HEIGHT * 3), "rgb8", 3), (depth, bytes(WIDTH * HEIGHT * 4), "32FC1", 4)]
    state = JointState(name=[f"j{i}" for i in range(15)], position=[0.0] * 15, velocity=[0.0] * 15)
    ticks = [0]
    per_frame = int(round(CLOCK_RATE / CAMERA_RATE))

    def tick():
        ticks[0] += 1
        clock.publish(Clock())
        if ticks[0] % 2 == 0:
            joints.publish(state)
        if ticks[0] % per_frame == 0:
            for pub, data, encoding, size in frames:
                pub.publish(Image(height=HEIGHT, width=WIDTH, encoding=encoding, step=WIDTH * size, data=data))
            info.publish(CameraInfo())

    node.create_timer(1.0 / CLOCK_RATE, tick)
    rclpy.spin(node)


def _reader(victim: bool) -> None:
    """Count what arrives; print 'colour depth info' counts every 0.1 s. The victim is slow, as a perception node
    is, so that a kill finds it in the middle of its work."""
    rclpy.init()
    node = rclpy.create_node("killed_reader_victim" if victim else "killed_reader_recorder")
    counts = {"c": 0, "d": 0, "i": 0}

    def counter(key, work):
        def take(_):
            if key:
                counts[key] += 1
            if work:
                time.sleep(work * random.random())
        return take

    # the topics' contract QoS, the recorder's as ours records (deeper, the bytes undecoded)
    def sub(msg_type, topic, take):
        profile = qos(topic) if victim else recorder_qos(topic)
        node.create_subscription(msg_type, f"/bench{topic.name}", take, profile, raw=not victim)

    work = 0.03 if victim else 0.0
    sub(Image, bow.COLOR_IMAGE, counter("c", work))
    sub(Image, bow.DEPTH_IMAGE, counter("d", work))
    sub(CameraInfo, bow.COLOR_INFO, counter("i", 0.0))
    sub(Clock, bow.CLOCK, counter(None, 0.0))
    sub(JointState, bow.JOINT_STATES, counter(None, 0.001 if victim else 0.0))
    node.create_timer(0.1, lambda: print(counts["c"], counts["d"], counts["i"], flush=True))
    rclpy.spin(node)


def _spawn(role: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", __name__, role], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, bufsize=1)


def killed_reader(seconds: float = 1.5, kills: int = 25) -> dict:
    """Kill the image reader ``kills`` times; after each kill count the recorder's images for ``seconds`` [s] of
    wall time. A kill stalls when the recorder got fewer images than DELIVERED of its camera infos, or when the new
    reader got no image within FIRST_IMAGE_WAIT."""
    publisher, recorder = _spawn("publisher"), _spawn("recorder")
    latest = [0, 0, 0]

    def follow():
        for line in recorder.stdout:
            latest[:] = [int(x) for x in line.split()]

    threading.Thread(target=follow, daemon=True).start()
    stalled, starved, first_images, shares = 0, 0, [], []
    try:
        time.sleep(5.0)  # discovery, and the recorder's first images
        for _ in range(kills):
            victim, t0, first = _spawn("victim"), time.monotonic(), None
            after = random.uniform(0.2, 1.2)  # [s] from its first image to the kill
            for line in victim.stdout:
                colour, depth, _ = (int(x) for x in line.split())
                now = time.monotonic() - t0
                if first is None and colour and depth:
                    first = now
                if (first is not None and now > first + after) or now > FIRST_IMAGE_WAIT:
                    break
            victim.send_signal(signal.SIGKILL)
            victim.wait()
            before = latest[:]
            time.sleep(seconds)
            got = [b - a for a, b in zip(before, latest)]
            share = min(got[0], got[1]) / max(got[2], 1)
            shares.append(share)
            starved += first is None
            stalled += first is None or share < DELIVERED
            if first is not None:
                first_images.append(first)
    finally:
        for p in (publisher, recorder):
            p.kill()
            p.wait()
    return {"kills": kills, "stalled": stalled, "new_reader_starved": starved,
            "images_after_kill_share_min": round(min(shares), 3),
            "first_image_s_median": round(statistics.median(first_images), 3) if first_images else None,
            "profile": os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")}


if __name__ == "__main__":
    {"publisher": _publisher, "recorder": lambda: _reader(False), "victim": lambda: _reader(True)}[sys.argv[1]]()
