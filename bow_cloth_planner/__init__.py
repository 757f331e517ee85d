"""bow_cloth_planner: the offline strain optimisation of eq. 4 and the online pose lookup node.

Registered as an ament package; its contents arrive with the planner issue.
"""
