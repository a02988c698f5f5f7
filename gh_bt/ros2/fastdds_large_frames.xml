<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for gh-bt nodes on a robot: depth frames (848x480x2 bytes = 814 KB) are
     larger than Fast DDS's default shared-memory segment (512 KB), and best-effort frames that
     do not fit are mostly lost between processes. A 16 MB segment and 4 MB UDP socket buffers
     carry them. gh-bt uses it when no Fast DDS profile is set (docs/ros2.md); a camera driver in
     another process needs it too: FASTDDS_DEFAULT_PROFILES_FILE=<this file>. -->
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
