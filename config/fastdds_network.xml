<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS profile of bow-cloth processes whose ROS_AUTOMATIC_DISCOVERY_RANGE is not LOCALHOST (a graph
     across computers): config/fastdds.xml without its loopback-only user data, which would keep the other
     computers' readers from getting anything. Two changes from Fast DDS's defaults, as there:
     - a reliable writer's heartbeat every 0.1 s, not 3 s (a restarted node gets its input at once, not ~2 s late);
     - a participant's lease 5 s (announced every 1 s), not 20 s: a process that died without leaving stays
       matched, and listed in the graph, until its lease runs out.
     Readers on the same computer still get user data over shared memory here, which a SIGKILLed image reader can
     jam for the others: on one computer, prefer config/fastdds.xml (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, no
     ROS_STATIC_PEERS), which says why. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="bow_cloth_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>5</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>1</sec>
            <nanosec>0</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="bow_cloth_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
