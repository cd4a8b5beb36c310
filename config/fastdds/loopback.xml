<?xml version="1.0" encoding="UTF-8"?>
<!--
  csad-dp: Fast DDS participant profile for single-machine runs and the tests
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). LOCALHOST limits discovery, not exposure: with the
  built-in transports every participant binds its UDP ports on 0.0.0.0 and accepts unicast from
  any host that names it as a static peer. This profile replaces the built-in transports with
  shared memory and a UDPv4 transport whose interface allowlist is 127.0.0.1 only, so the
  participant's sockets are bound to the loopback address and nothing from another interface
  reaches a node (tests/system/test_isolation.py proves it across network namespaces).
  Used through FASTRTPS_DEFAULT_PROFILES_FILE (Fast DDS 2.x; FASTDDS_DEFAULT_PROFILES_FILE for 3.x)
  by scripts/run_4corner.sh, scripts/test.sh and tests/conftest.py; not in run_4corner.sh's
  multi-host mode (- -hosts), which must be reachable on the hosts' network.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>csad_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>csad_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="csad_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>csad_shm</transport_id>
          <transport_id>csad_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
