<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile every softleg node loads unless FASTRTPS_DEFAULT_PROFILES_FILE
     is set already (softleg_control.ros.node_main.use_discovery_profile): the participant
     announces itself every 0.1 s instead of every 3 s. With ROS_AUTOMATIC_DISCOVERY_RANGE=
     LOCALHOST two participants that start after the others can miss each other's initial
     announcements and then meet only at the next periodic one: the README's three by-hand
     commands lost the controller's side of the bag in 3 of 4 runs (the recorder met the
     controller after the 0.5 s run had ended), test_realtime.py's start orders 3 of 6; with
     0.25 s 1 of 30 still paired late, with 0.1 s none of 24. The lease (how long a silent participant is kept) stays
     Fast DDS's 20 s. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="softleg_discovery" is_default_profile="true">
      <rtps>
        <builtin>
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
