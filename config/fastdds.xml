<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS profile every bow-cloth process runs with (FASTRTPS_DEFAULT_PROFILES_FILE; `bow-cloth` sets it
     unless it is set already). Three changes from Fast DDS's defaults:
     - User data over UDP on loopback only, not shared memory. With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
       rmw_fastrtps gives every participant a shared-memory transport with Fast DDS's default 512-KB segment,
       and a colour plus a depth image (537 KB a frame) go through it in 64-KB fragments: when one image reader
       was SIGKILLed, the others got a quarter of the images for seconds, or a restarted reader none (10 of 50
       kills, against 0 of 50 over UDP). The participant's readers announce only this UDP locator, so writers
       send to them over UDP; the CPU of the whole graph is the same, the image's latency one state period more.
     - A reliable writer's heartbeat every 0.1 s, not 3 s. A sample a reader dropped (a restarted node whose
       reader had not yet matched the writer that already sent to it) holds back every later sample of that topic
       until the next heartbeat: with the default, a restarted node got its input ~2 s late.
     - A participant's lease 5 s (announced every 1 s), not 20 s (every 3 s): a process that died without
       leaving (a crash, SIGKILL) stays matched, and listed in the graph, until its lease runs out.
     ROS 2 QoS (reliability, history, depth, durability) still comes from each node. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="bow_cloth_participant" is_default_profile="true">
    <rtps>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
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
