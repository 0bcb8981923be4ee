<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile for the softleg nodes on one machine: UDPv4 on the loopback
     interface only, no shared memory. Use it with
       export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/fastdds_udp.xml
       export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
     before starting the nodes (every process of the loop). SUBNET, because under LOCALHOST
     rmw_fastrtps (Jazzy) adds the shared-memory transport whatever this file or
     FASTDDS_BUILTIN_TRANSPORTS say; the interface list below keeps discovery and data on
     127.0.0.1 all the same, and the initial peer finds the other processes there. Shared
     memory is what lost a restarted controller (Fast DDS 2.14: the new process takes the dead
     one's port, the survivor keeps writing into the old segment; eProsima/Fast-DDS#5053):
     BENCHMARKS.md ("Reconnection") has the restarts measured with each transport. Announcements
     every 0.1 s as config/fastdds_discovery.xml, which this file replaces. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>softleg_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="softleg_udp_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>softleg_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>100000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
