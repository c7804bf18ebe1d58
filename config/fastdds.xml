<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults for the processes `bento launch` starts (FASTRTPS_DEFAULT_PROFILES_FILE;
     ROS QoS is applied on top, so only what ROS does not set comes from here). A graph
     launched with the network option of bento launch gets its own profile instead
     (bento_control.launch.transport, docs/network.md).

     Transports: UDP on 127.0.0.1 only, and shared memory. ROS_AUTOMATIC_DISCOVERY_RANGE=
     LOCALHOST alone only turns multicast off: the participant would still listen on every
     address, and a host naming this one in its ROS_STATIC_PEERS would join the graph. With
     this whitelist nothing listens on another address (measured: test/test_netns.py).

     heartbeatPeriod: a reliable writer's heartbeat tells a reader what it may have missed;
     until one comes, a reader holds every later sample back (delivery is in order). Fast DDS
     waits 3 s by default, so a sample dropped in a burst (a restarted recorder receiving
     the publishers' history of ~10 topics at once) stalls that topic for up to 3 s, and a
     session ending meanwhile loses it. 100 ms, as rmw_connextdds sets for ROS. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>bento_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>bento_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bento_local" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>bento_loopback</transport_id>
          <transport_id>bento_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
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
