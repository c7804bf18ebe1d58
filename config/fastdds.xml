<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every participant we start on this host (FASTRTPS_DEFAULT_PROFILES_FILE,
     with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: bento_control.launch.transport): the
     nodes of a local graph, the launcher, the `bento topic`/`bento node` verbs, the test
     process. ROS QoS is applied on top, so only what ROS does not set comes from here. A
     graph launched with the network option of bento launch gets its own profile instead
     (docs/network.md), and so does a lab that names its own file.

     Transports: UDP on 127.0.0.1 only, discovery unicast to this host, no shared memory.
     - ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone only turns multicast off: the participant
       would still listen on every address, and a host naming this one in its
       ROS_STATIC_PEERS would join the graph. With this whitelist nothing listens on another
       address (measured: test/test_netns.py). The range is SYSTEM_DEFAULT because under
       LOCALHOST rmw_fastrtps (Jazzy) appends its own shared-memory and unrestricted UDP
       transports to the profile's; the builtin locators below do what LOCALHOST does
       (unicast discovery to 127.0.0.1, no multicast locator) by themselves.
     - No shared memory: every participant that has it takes a port in one host-wide range
       (7000-7399, whatever its domain) under a named mutex that Fast DDS 2.14 (the Jazzy
       wheels) gives up on after 2 s and may recreate under a participant that still holds
       it (eProsima/Fast-DDS#6117): starting participants printed "Failed init_port ...
       open_and_lock_file failed", one hung in SharedMemManager::Port::regenerate_port (gdb),
       and one wedged port spoiled later participants in every domain (docs/testing.md).
       Loopback UDP costs the lockstep graph nothing measurable here (bento bench floor:
       18.1-20.8x real time with shared memory, 18.8-19.7x without).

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
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bento_local" is_default_profile="true">
      <rtps>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
        </builtin>
        <userTransports>
          <transport_id>bento_loopback</transport_id>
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
