<?xml version="1.0" encoding="UTF-8"?>
<!-- Participant profiles of Hybrid Rehab. Topic QoS contracts live in common/src/topics.cpp;
     these profiles choose discovery timing and transports per deployment. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <!-- Default: shared memory + UDPv4 (Fast DDS built-ins). A participant that stops announcing
         itself is dropped after 1 s (the default is 20 s), so a dead host is noticed quickly. -->
    <participant profile_name="rehab_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>1</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
            <initialAnnouncements><count>5</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>

    <!-- UDPv4 only (no shared memory): for hosts in separate network namespaces and for measuring
         the transport's cost. -->
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rehab_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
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
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
