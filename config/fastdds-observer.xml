<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the short-lived observers: the `bento topic` and `bento node` verbs
     (bento_control.launch.transport.observer_environment). UDP on 127.0.0.1 only, as the
     graph's own profile (fastdds.xml), and no shared memory: a participant that opens a
     shared-memory port contends for that port's lock with every other one starting on the
     host, and Fast DDS 2.14 (the Jazzy wheels) gives up after 2 s, logs "Failed init_port
     ... open_and_lock_file failed" on stdout, and may recreate the port's mutex under a
     participant that still holds it (eProsima/Fast-DDS#6117): ~20 verbs started at once on
     a loaded 2-core machine printed that line, and one of them hung in
     SharedMemManager::Port::regenerate_port. Without shared memory an observer talks to
     the graph over loopback UDP, which every graph participant has too. -->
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
    <participant profile_name="bento_observer" is_default_profile="true">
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
  </profiles>
</dds>
