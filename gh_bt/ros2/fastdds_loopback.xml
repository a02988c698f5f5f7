<?xml version="1.0" encoding="UTF-8" ?>
<!-- Tests and tools (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST): as fastdds_large_frames.xml,
     and UDP only on the loopback interface. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>gh_bt_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>gh_bt_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="gh_bt" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>gh_bt_shm</transport_id>
          <transport_id>gh_bt_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <!-- Reliable writers announce what they sent every 100 ms (Fast DDS's default is 3 s), so
         that a subscriber's acknowledgement comes within about 0.1 s: the executive confirms
         that its last zero velocity was delivered before it exits. -->
    <data_writer profile_name="gh_bt_writer" is_default_profile="true">
      <times>
        <heartbeat_period><sec>0</sec><nanosec>100000000</nanosec></heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
