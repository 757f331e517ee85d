# Pose lookup (bow_cloth_planner pose_lookup): psi_H -> psi_R^d through the table of eq. 4.
pose_lookup:
  ros__parameters:
    use_sim_time: true          # against the fake BOW; false on the real robot
    table_path: ""              # empty: the shipped config/pose_lookup.json (bow-cloth build-lookup)
    reject_hold: 0.5            # [s] no output this long after an invalid human frame
    diagnostics_period: 1.0     # [s]
