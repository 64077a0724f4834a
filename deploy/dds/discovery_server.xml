<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of a deployment with a Fast DDS Discovery Server (deploy/clinic.json).
     This file is a template: `rehab launch` replaces ${REHAB_DS_ADDRESS} and ${REHAB_DS_PORT} with
     the deployment's "variables" (or environment variables of the same name) and passes the result
     to every service with dash-dash-dds-profiles. Server id 0 of `fastdds discovery` has the GUID prefix
     44.53.00.5f.45.50.52.4f.53.49.4d.41. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>

    <!-- A client of the discovery server: no multicast discovery; it announces itself to the
         server and learns of its peers from it. UDPv4 only, so it works across hosts and
         network namespaces alike. -->
    <participant profile_name="rehab_ds_client">
      <rtps>
        <userTransports><transport_id>rehab_udp</transport_id></userTransports>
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
  </profiles>
</dds>
