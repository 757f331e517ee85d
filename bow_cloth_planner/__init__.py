"""bow_cloth_planner: the offline strain optimisation of eq. 4 and the online pose lookup node.

Eq. 4 over the sheet model (:mod:`~bow_cloth_planner.optimal_pose`), the table over the person's grip
(:mod:`~bow_cloth_planner.table`, built by :mod:`~bow_cloth_planner.build_lookup`), its pictures, and the lookup
node (:mod:`~bow_cloth_planner.lookup_node`).
"""
