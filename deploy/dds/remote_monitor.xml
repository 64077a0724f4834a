<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of remote tele-rehabilitation monitoring (deploy/remote_monitor.json): a
     clinic with a Fast DDS Discovery Server and a remote station that reaches the clinic only over
     TCP. A template: `rehab launch` replaces each dollar-brace variable with the deployment's
     "variables" (or environment variables of the same name).

     Who listens, who connects (README "Remote monitoring over TCP"):
     - the discovery server listens on UDP REHAB_DS_PORT (the clinic) and on TCP REHAB_DS_TCP_PORT;
     - remote_relay (on the station) reads the bed's monitoring streams with a clinic participant
       (UDP only) and writes them with a TCP-only participant listening on REHAB_RELAY_TCP_PORT;
     - the remote station is TCP only and listens nowhere: it connects to both ports, and the
       server's discovery data and the relay's samples come back over its own connections, so
       only the clinic's two TCP ports need to be reachable.
     With Fast DDS 2.9 a TCP pair in which both sides listen never exchanged data here.
     Clinic participants have no TCP transport and the relay's TCP side has no reader: nothing a
     remote participant writes has a reader it could reach.

     TCP locators name a physical port (the TCP port) and a logical port (the RTPS port inside the
     connection). The server's TCP locator gives both explicitly, the same number, and every
     RemoteServer entry over TCP names the same pair. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
      <!-- The discovery server's TCP side. -->
      <transport_descriptor>
        <transport_id>rehab_ds_tcp</transport_id>
        <type>TCPv4</type>
        <listening_ports><port>${REHAB_DS_TCP_PORT}</port></listening_ports>
        <enable_tcp_nodelay>true</enable_tcp_nodelay>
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

    <!-- fast-discovery-server -x rehab_ds_server_tcp@FILE: server id 0 on UDP and TCP. -->
    <participant profile_name="rehab_ds_server_tcp">
      <rtps>
        <prefix>44.53.00.5f.45.50.52.4f.53.49.4d.41</prefix>
        <userTransports>
          <transport_id>rehab_udp</transport_id>
          <transport_id>rehab_ds_tcp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SERVER</discoveryProtocol>
            <leaseDuration><sec>1</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>${REHAB_DS_ADDRESS}</address><port>${REHAB_DS_PORT}</port></udpv4></locator>
            <locator>
              <tcpv4>
                <address>${REHAB_DS_ADDRESS}</address>
                <physical_port>${REHAB_DS_TCP_PORT}</physical_port>
                <port>${REHAB_DS_TCP_PORT}</port>
              </tcpv4>
            </locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>

    <!-- Every participant of the clinic: a client of the server over UDP, no TCP transport. -->
    <participant profile_name="rehab_ds_client_clinic">
      <rtps>
        <userTransports>
          <transport_id>rehab_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>CLIENT</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator><udpv4><address>${REHAB_DS_ADDRESS}</address><port>${REHAB_DS_PORT}</port></udpv4></locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
            <clientAnnouncementPeriod><sec>0</sec><nanosec>250000000</nanosec></clientAnnouncementPeriod>
            <leaseDuration><sec>1</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>

    <!-- remote_relay's TCP side: TCP only, a client of the server's TCP locator, writers only. -->
    <participant profile_name="rehab_relay_tcp">
      <rtps>
        <userTransports><transport_id>rehab_relay_tcp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>CLIENT</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator>
                    <tcpv4>
                      <address>${REHAB_DS_ADDRESS}</address>
                      <physical_port>${REHAB_DS_TCP_PORT}</physical_port>
                      <port>${REHAB_DS_TCP_PORT}</port>
                    </tcpv4>
                  </locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
            <clientAnnouncementPeriod><sec>0</sec><nanosec>250000000</nanosec></clientAnnouncementPeriod>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <!-- The remote station: TCP only, a client of the server's TCP locator. -->
    <participant profile_name="rehab_ds_client_remote">
      <rtps>
        <userTransports><transport_id>rehab_remote_tcp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>CLIENT</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator>
                    <tcpv4>
                      <address>${REHAB_DS_ADDRESS}</address>
                      <physical_port>${REHAB_DS_TCP_PORT}</physical_port>
                      <port>${REHAB_DS_TCP_PORT}</port>
                    </tcpv4>
                  </locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
            <clientAnnouncementPeriod><sec>0</sec><nanosec>250000000</nanosec></clientAnnouncementPeriod>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
