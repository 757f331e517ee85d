<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS profile every bow-cloth process runs with (FASTRTPS_DEFAULT_PROFILES_FILE; `bow-cloth` sets it
     unless it is set already). One change from Fast DDS's defaults: a reliable writer's heartbeat every 0.1 s,
     not 3 s. A sample a reader dropped (a restarted node whose reader had not yet matched the writer that already
     sent to it) holds back every later sample of that topic until the next heartbeat: with the default, a
     restarted node got its input ~2 s late. ROS 2 QoS (reliability, history, depth, durability) still comes
     from each node. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="bow_cloth_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
