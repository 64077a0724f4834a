<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of Hybrid Rehab on one host. Topic QoS contracts live in
     common/src/topics.cpp; these profiles choose discovery timing and transports per deployment.

     Discovery runs over one unicast UDP port per participant on 127.0.0.1 (no multicast; the
     initial peers are the ports of participant ids 0-31 on this host). Fast DDS 2.9.1 matches the
     security handshake endpoints of a newly discovered participant in shared temporary objects
     without a lock (SecurityManager::match_builtin_endpoints; fixed upstream by
     eProsima/Fast-DDS#3362, not in Debian's 2.9.1): when discovery data arrives on two receive
     threads at once (multicast and unicast, or shared memory), one of two peers can stay
     unauthenticated for good. With every discovery message on one socket and one thread, 0 of 30
     secured launches left a pair unmatched, against 15 of 30 with multicast discovery
     (docs/security.md). User data still goes over shared memory. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <!-- Default: shared memory + UDPv4. A participant that stops announcing itself is dropped after
         1 s (the default is 20 s; 3 s with DDS Security, dds.cpp), so a dead process is noticed quickly. -->
    <participant profile_name="rehab_participant" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>rehab_shm</transport_id><transport_id>rehab_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>1</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
            <initialAnnouncements><count>5</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>

    <!-- UDPv4 only (no shared memory), on this host: for measuring the transport's cost. Hosts of
         their own (network namespaces, a board and a PC) use deploy/dds/hosts.xml. -->
    <participant profile_name="rehab_participant_udp">
      <rtps>
        <userTransports><transport_id>rehab_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>1</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
            <initialAnnouncements><count>5</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
