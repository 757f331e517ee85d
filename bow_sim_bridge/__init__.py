"""bow_sim_bridge: the fake Baxter-On-Wheels, a pybullet world that speaks the real robot's topics.

Core modules (no rclpy): :mod:`~bow_sim_bridge.unicycle` (eq. 2), :mod:`~bow_sim_bridge.camera`
(pinhole intrinsics and pybullet's matrices), :mod:`~bow_sim_bridge.world` (robot, joint integration,
rendering), :mod:`~bow_sim_bridge.cloth` (the sheet, its settings and V of eq. 3), :mod:`~bow_sim_bridge.sheet_solver`
(its compiled step, the authors' Bullet settings), :mod:`~bow_sim_bridge.person` (the simulated person and the
paper's paths), :mod:`~bow_sim_bridge.scene` (robot, sheet and person together), :mod:`~bow_sim_bridge.render`
(the camera's render copy in a process of its own).
Nodes: :mod:`~bow_sim_bridge.fake_bow_node`, :mod:`~bow_sim_bridge.ground_truth_hands`.
"""
