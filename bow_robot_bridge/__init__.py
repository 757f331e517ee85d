"""The physical BOW's side of the graph: nodes that turn the lab's Robot Raconteur services (Baxter's arms and
head, the Kinect v2) and the wheelchair's command into the topics the fake BOW speaks (``docs/interfaces.md``),
and stand-ins of those services for rehearsal without the robot (``docs/real_robot.md``)."""
