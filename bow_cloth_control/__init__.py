"""bow_cloth_control: the robot-side core of bow-cloth.

Owns the interface contract every node speaks (:mod:`bow_cloth_control.interface`), the message
conversions (:mod:`bow_cloth_control.ros_io`), the parameter schema helper
(:mod:`bow_cloth_control.node_params`), the task frame (eq. 1, :mod:`bow_cloth_control.task_frame`), the
task controller (eqs. 5-7, :mod:`bow_cloth_control.task_controller`) and the whole-body QP (eqs. 8-11,
:mod:`bow_cloth_control.wholebody_qp`), with their nodes.
"""
