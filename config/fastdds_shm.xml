<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile for the softleg nodes on one machine: the shared-memory
     transport only (no UDP data path beside it). Use it with
       export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/fastdds_shm.xml
     before starting the nodes (every process of the loop). Data sharing (zero copy) is not
     possible here: JointState and Float64MultiArray are unbounded types. BENCHMARKS.md
     ("Realtime loop") has what it measured. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>softleg_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="softleg_shm_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>softleg_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>   <!-- as config/fastdds_discovery.xml, which this file replaces -->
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
