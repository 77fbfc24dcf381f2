<?xml version="1.0" encoding="UTF-8" ?>
<!--
  FindShape Fleet, local runs (scripts/fleet.py without network discovery): Fast DDS uses
  only the loopback interface and shared memory, so its sockets are bound to 127.0.0.1.
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone only stops multicast discovery: a host that
  names this one in its ROS_STATIC_PEERS still reaches the fleet (docs/ros.md, Security).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>findshape_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <!-- 16 MB, not the default 512 KB: a 480 px render frame (~0.8 MB) did not fit and
           went in UDP fragments, of which best effort lost whole frames under load -->
      <transport_id>findshape_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <!-- 4096, not 512: a recorder starved of CPU overflowed its port's queue (each overflow
           is a lost sample, repaired only at the writer's next heartbeat) -->
      <port_queue_capacity>4096</port_queue_capacity>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="findshape_local" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>findshape_loopback</transport_id>
        <transport_id>findshape_shm</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <!-- Reliable writers announce what they sent every 100 ms, not every 3 s: a sample lost on
       the way (a full queue on a loaded machine) holds back every later one on its topic
       until the reader hears a heartbeat, and a node that exits before then took them with
       it (a bag of a finished run missed its last observations) -->
  <data_writer profile_name="findshape_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
