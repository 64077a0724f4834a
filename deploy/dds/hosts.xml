<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of a deployment over several hosts without a discovery server
     (deploy/board_pc.json). A template: `rehab launch` replaces each dollar-brace variable with the
     deployment's or host's "variables" (an environment variable of the same name overrides them).

     UDPv4 only. Discovery runs over one unicast port of the host's own address, REHAB_HOST_ADDRESS
     (no multicast), to the initial peers REHAB_BOARD_ADDRESS and REHAB_PC_ADDRESS (participant ids
     0-31 on each) and REHAB_PEER_ADDRESS (a third host, e.g. a monitoring station; defaults to this
     host): every discovery message on one socket and one thread, which Fast DDS 2.9.1's security
     handshake needs (deploy/dds/profiles.xml, docs/security.md). Every host must be able to reach
     the hosts it names. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rehab_participant_hosts">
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
            <locator><udpv4><address>${REHAB_HOST_ADDRESS}</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>${REHAB_BOARD_ADDRESS}</address></udpv4></locator>
            <locator><udpv4><address>${REHAB_PC_ADDRESS}</address></udpv4></locator>
            <locator><udpv4><address>${REHAB_PEER_ADDRESS}</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
