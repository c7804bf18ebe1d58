<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults for the nodes `bento launch` starts (FASTRTPS_DEFAULT_PROFILES_FILE;
     ROS QoS is applied on top, so only what ROS does not set comes from here).

     heartbeatPeriod: a reliable writer's heartbeat tells a reader what it may have missed;
     until one comes, a reader holds every later sample back (delivery is in order). Fast DDS
     waits 3 s by default, so a sample dropped in a burst (a restarted recorder receiving
     the publishers' history of ~10 topics at once) stalls that topic for up to 3 s, and a
     session ending meanwhile loses it. 100 ms, as rmw_connextdds sets for ROS. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="bento_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
