<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of a clinic (deploy/clinic.json): one host per bed and a monitoring
     station. A template: `rehab launch` replaces each dollar-brace variable with the deployment's or
     host's "variables" (an environment variable of the same name overrides them).

     UDPv4 only, discovery by unicast (no multicast, no discovery server): every participant listens
     for discovery on one port of its host's own address, REHAB_HOST_ADDRESS, and announces itself to
     its own host and to the station, REHAB_STATION_ADDRESS (participant ids 0-31 on each). So a bed's
     processes find each other and the station, the station's monitor finds every bed from their
     announcements, and no bed ever discovers another.

     Why not a Fast DDS Discovery Server: in Fast DDS 2.9.1 its clients and server never run the DDS
     Security handshake (PDPClient and PDPServer have no security code; secure discovery servers came
     with Fast DDS 2.10), so every protected endpoint stays unmatched (docs/security.md). One port and
     one thread for discovery also avoid 2.9.1's handshake race (deploy/dds/profiles.xml). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rehab_participant_clinic">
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
            <locator><udpv4><address>${REHAB_HOST_ADDRESS}</address></udpv4></locator>
            <locator><udpv4><address>${REHAB_STATION_ADDRESS}</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
