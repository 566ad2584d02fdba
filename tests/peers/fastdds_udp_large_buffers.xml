<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the rclpy peer (tests/node_interop.rs): UDPv4 only, like
     FASTDDS_BUILTIN_TRANSPORTS=UDPv4 (no shared memory: the Rust node speaks UDP only), with 4 MB
     socket buffers. With the kernel's default receive buffer (212 KB) a message of several
     hundred KB sent by RustDDS as one burst of fragments overflows the socket and never
     completes: hsfm's MarkerArray at the default mesh decimation is about 190 KB per person. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udpv4_large_buffers</transport_id>
        <type>UDPv4</type>
        <receiveBufferSize>4194304</receiveBufferSize>
        <sendBufferSize>4194304</sendBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hsfm_test_peer" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udpv4_large_buffers</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
