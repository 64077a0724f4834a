<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of remote tele-rehabilitation monitoring (deploy/remote_monitor.json): a
     clinic (a bed and a station) and a remote station that reaches the clinic only over TCP. A
     template: `rehab launch` replaces each dollar-brace variable with the deployment's "variables"
     (or environment variables of the same name).

     Who listens, who connects (README "Remote monitoring over TCP"):
     - the clinic's participants discover each other by unicast UDP (as deploy/dds/clinic.xml): each
       listens on its host's own address, REHAB_HOST_ADDRESS, and announces itself to its host and to
       the station, REHAB_STATION_ADDRESS;
     - remote_relay (on the station) reads the bed's monitoring streams with a clinic participant and
       writes them with a TCP-only participant listening on REHAB_RELAY_TCP_PORT;
     - the remote station is TCP only and listens nowhere: its participants announce themselves to
       the relay's TCP port (their initial peer) and everything comes back over their own
       connections, so only that one TCP port of the clinic needs to be reachable.
     With Fast DDS 2.9 a TCP pair in which both sides listen never exchanged data here. No discovery
     server: in Fast DDS 2.9.1 a discovery server and its clients never run the DDS Security
     handshake (docs/security.md). The clinic's participants have no TCP transport and the relay's
     TCP side has no reader: nothing a remote participant writes has a reader it could reach.

     TCP locators name a physical port (the TCP port) and a logical port (the RTPS port inside the
     connection): the relay's names both, the same number, and the remote's initial peer the same. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <!-- remote_relay's TCP side. -->
      <transport_descriptor>
        <transport_id>rehab_relay_tcp</transport_id>
        <type>TCPv4</type>
        <listening_ports><port>${REHAB_RELAY_TCP_PORT}</port></listening_ports>
        <enable_tcp_nodelay>true</enable_tcp_nodelay>
      </transport_descriptor>
      <!-- The remote station's TCP side: connects out, never listens. -->
      <transport_descriptor>
        <transport_id>rehab_remote_tcp</transport_id>
        <type>TCPv4</type>
        <enable_tcp_nodelay>true</enable_tcp_nodelay>
      </transport_descriptor>
    </transport_descriptors>

    <!-- Every participant of the clinic (the bed's services, the relay's clinic side): UDP only. -->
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

    <!-- remote_relay's TCP side: TCP only, listening; writers only. -->
    <participant profile_name="rehab_relay_tcp">
      <rtps>
        <userTransports><transport_id>rehab_relay_tcp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator>
              <tcpv4>
                <address>${REHAB_STATION_ADDRESS}</address>
                <physical_port>${REHAB_RELAY_TCP_PORT}</physical_port>
                <port>${REHAB_RELAY_TCP_PORT}</port>
              </tcpv4>
            </locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>

    <!-- The remote station: TCP only, announcing itself to the relay's TCP port. -->
    <participant profile_name="rehab_remote_tcp">
      <rtps>
        <userTransports><transport_id>rehab_remote_tcp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <initialPeersList>
            <locator>
              <tcpv4>
                <address>${REHAB_STATION_ADDRESS}</address>
                <physical_port>${REHAB_RELAY_TCP_PORT}</physical_port>
                <port>${REHAB_RELAY_TCP_PORT}</port>
              </tcpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
