<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile for syba_ros: shared memory with a 16 MB segment first (a raw
     bgr8 1242x375 frame is 1.4 MB; the default 0.5 MB segment makes best-effort readers lose
     about a third of them), UDPv4 kept so other machines of the ROS domain still connect.
     Use: export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/syba_ros/config/fastdds_shm.xml -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>syba_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>syba_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="syba_ros_shm" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>syba_shm</transport_id>
        <transport_id>syba_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
