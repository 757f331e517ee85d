"""Shared fixtures: a private ROS context on a ROS domain of its own for every test.

DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, the network rule of these machines) with
the shipped Fast DDS profile, as ``bow-cloth`` runs it, and ``domain_coordinator`` hands each test a domain
id no other process on this machine holds, so two test runs never cross-talk.
"""
from __future__ import annotations

import os
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from bow_cloth_bringup.middleware import prepare_environment  # noqa: E402

prepare_environment()  # before the first ROS context of this process and of every one it starts

import domain_coordinator  # noqa: E402
import pytest  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402


@pytest.fixture
def ros_domain():
    """A ROS domain id reserved on this machine for the test's duration (also exported for subprocesses)."""
    with domain_coordinator.domain_id() as domain:
        old = os.environ.get("ROS_DOMAIN_ID")
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        try:
            yield domain
        finally:
            if old is None:
                os.environ.pop("ROS_DOMAIN_ID", None)
            else:
                os.environ["ROS_DOMAIN_ID"] = old


def pytest_sessionstart(session):
    """Compile (or load) every numba kernel once before any test (xdist's workers start after this), so that
    the workers and the node processes the tests start load them from numba's cache rather than each compiling
    them at once (~20 s after an install)."""
    from bow_cloth_bringup import kernels

    kernels.compile_all()


def pytest_collection_modifyitems(session, config, items):
    """The slow tests (whole-graph runs, 10-120 s each) first: two xdist workers take the next test as each
    finishes, so the quick ones fill in at the end rather than one long run finishing alone."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def make_context(domain: int, args=None) -> Context:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, args=args)
    return ctx


@pytest.fixture
def ros_context(ros_domain):
    """A private, initialised rclpy context on the test's own domain."""
    ctx = make_context(ros_domain)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor, predicate, timeout: float, step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` [s] of wall time has passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return predicate()
