"""Head-camera rendering off the physics thread: a render copy of the scene in a process of its own.

TinyRenderer needs ~20-35 ms for a 320x240 frame, as long as ~10 physics steps. The physics thread
sends a :class:`Snapshot` of everything that moves (robot joints and base, person, sheet nodes) to a
child process that holds its own pybullet copy of the scene (same URDF, person bodies, obstacles and
sheet mesh), poses it and renders; the frame comes back stamped with the snapshot's sim time, as a
real camera's frame carries its exposure time. Both cores work at once.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np

from bow_sim_bridge import floor
from bow_sim_bridge.camera import PinholeCamera
from bow_sim_bridge.scene import CoTransportScene
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BowWorld, new_client


@dataclass(frozen=True)
class SceneConfig:
    """What the render copy needs to build the scene once."""

    urdf_path: str
    arm_q0: tuple
    base: Pose2D
    head_pan: float
    camera: PinholeCamera
    scene_spec: object | None  # SceneSpec, or None for the robot alone


@dataclass(frozen=True)
class Snapshot:
    """Everything that moves, at sim time ``t``."""

    t: float
    q: np.ndarray  # (14,) [rad]
    base: Pose2D
    head_pan: float
    person: Pose2D | None = None
    hands: tuple | None = None  # (left (3,), right (3,)) [m]
    cloth: np.ndarray | None = None  # (N, 3) [m]


def snapshot(world, scene=None) -> Snapshot:
    if scene is None:
        return Snapshot(world.time, world.q.copy(), world.base, world.head_pan)
    return Snapshot(world.time, world.q.copy(), world.base, world.head_pan, scene.person,
                    tuple(h.copy() for h in scene.hands), scene.sheet.positions())


class RenderCopy:
    """A scene built from a :class:`SceneConfig` that renders snapshots (used in the child process)."""

    def __init__(self, config: SceneConfig):
        self.camera = config.camera
        spec = config.scene_spec
        dt = spec.cloth.solver.time_step if spec is not None else 1.0  # never stepped: posed from snapshots
        self.world = BowWorld(new_client(), config.urdf_path, dt, np.array(config.arm_q0), config.base,
                              config.head_pan)
        self.scene = (CoTransportScene(self.world, config.scene_spec, drawn=True) if config.scene_spec is not None
                      else None)
        floor.warm_up()  # before the first frame: its render is due at its latency

    def render(self, snap: Snapshot) -> tuple[np.ndarray, np.ndarray]:
        self.world.set_state(snap.q, snap.base, snap.head_pan)
        if self.scene is not None and snap.cloth is not None:
            self.scene.person_body.place(snap.person, *snap.hands)
            self.scene.draw(snap.cloth)
        return self.world.render(self.camera)


def _serve(fd: int, nice: int = 0) -> None:
    """The child process: take ``nice``, build the scene, render every snapshot until told to stop."""
    if nice:
        os.nice(nice)
    with Connection(fd) as conn:
        copy = RenderCopy(conn.recv())
        conn.send("ready")
        while True:
            try:
                snap = conn.recv()
            except (EOFError, ConnectionResetError):
                break  # the parent is gone (or closed without a goodbye): nothing left to render for
            if snap is None:
                break
            rgb, depth = copy.render(snap)
            conn.send((snap.t, rgb, depth))


class AsyncRenderer:
    """Renders snapshots in a child process; at most one frame in flight.

    The child is a fresh interpreter (``python -m bow_sim_bridge.render``) holding one end of a Unix
    socket pair: no fork of a process that runs DDS threads, no re-import of the caller's main module.
    """

    def __init__(self, config: SceneConfig, timeout: float = 60.0, nice: int = 0):
        """``nice``: the child's niceness (positive: it yields the cores to the caller and its peers)."""
        ours, theirs = socket.socketpair()
        # the child sets its own niceness: no preexec_fn in a process that already runs DDS threads
        self._proc = subprocess.Popen([sys.executable, "-m", "bow_sim_bridge.render", str(theirs.fileno()),
                                       str(int(nice))], pass_fds=[theirs.fileno()], stdout=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        self.busy = False  # close() reads it, also when the start fails
        self._conn.send(config)
        try:
            ready = self._conn.poll(timeout) and self._conn.recv() == "ready"
        except EOFError:
            ready = False
        if not ready:
            self.close()
            raise RuntimeError(f"the render process did not start (exit code {self._proc.poll()})")

    def submit(self, snap: Snapshot) -> None:
        if self.busy:
            raise RuntimeError("a frame is already being rendered")
        self._conn.send(snap)
        self.busy = True

    def result(self, wait: bool) -> tuple | None:
        """(t, rgb, depth) of the frame in flight when done (or once it is, with ``wait``), else None."""
        if not self.busy or not (wait or self._conn.poll()):
            return None
        if wait and not self._conn.poll(30.0):
            raise RuntimeError("the render process did not answer in 30 s")
        self.busy = False
        try:
            return self._conn.recv()
        except EOFError:
            raise RuntimeError(f"the render process died (exit code {self._proc.poll()})") from None

    def close(self) -> None:
        try:
            if self.busy and self._conn.poll(5.0):
                # the child blocks sending a frame in flight (larger than the socket's buffer) until it is read,
                # and would only see the goodbye after that
                self._conn.recv()
            self._conn.send(None)
        except (OSError, EOFError):
            pass
        self.busy = False
        try:
            self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._conn.close()


if __name__ == "__main__":
    _serve(int(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 0)
