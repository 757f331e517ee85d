"""bow_sim_bridge: the fake Baxter-On-Wheels, a pybullet world that speaks the real robot's topics.

Core modules (no rclpy): :mod:`~bow_sim_bridge.unicycle` (eq. 2), :mod:`~bow_sim_bridge.camera`
(pinhole intrinsics and pybullet's matrices), :mod:`~bow_sim_bridge.world` (robot, joint integration,
rendering). Node: :mod:`~bow_sim_bridge.fake_bow_node`. Front door: :mod:`~bow_sim_bridge.cli`.
"""
