# The Kinect v2 on the physical BOW (bow_robot_bridge kinect): the lab's sensors.kinect2 host as the
# head camera's colour and registered depth. docs/real_robot.md: the calibration files.
kinect:
  ros__parameters:
    use_sim_time: false         # the physical robot has no /clock
    kinect_url: "tcp://localhost:8888/sensors.kinect2/Kinect"  # URL of the lab's Kinect v2 host
    calibration_dir: ""         # folder with iai_kinect2's calib_*.yaml files; empty: nominal values
    rate: 15.0                  # [Hz] rate the host is polled at (the hand extraction's camera rate)
    decimation: 4               # publish every n-th pixel of the colour camera (4: 480 x 270 from ...
    crop: [0.0, 0.0, 0.0, 0.0]  # [px] x0, y0, width, height of the published image in the decimated one
    color_order: "bgra"         # channel order of the host's colour data (the Kinect SDK's: bgra)
    mirrored: true              # the host's images are mirrored left-right (the Kinect SDK's are)
    depth_min: 0.5              # [m] nearer depth is -inf (REP-118)
    depth_max: 4.5              # [m] farther depth is +inf (REP-118)
    max_image_age: 0.2          # [s] a colour and depth pair that took longer to fetch is not published
    request_timeout: 1.0        # [s] a call the host does not answer within this fails (the link is remade)
    reconnect_min: 0.5          # [s] first wait before reconnecting to a lost host
    reconnect_max: 5.0          # [s] longest wait between reconnection attempts
    diagnostics_period: 1.0     # [s] period of /diagnostics
