<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile that keeps every DDS socket on 127.0.0.1: no multicast, no other
  interface. Used by `make test`, `make demo`, `make bench` and CI through
  FASTRTPS_DEFAULT_PROFILES_FILE, with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
  (LOCALHOST makes rmw_fastrtps add a transport of its own, with sockets on every
  interface; test_layout checks the sockets of a running node). A vehicle stack uses its
  own profile instead.

  - Discovery (metatraffic) is unicast UDP on 127.0.0.1 only.
  - User data goes over shared memory between processes of this machine (SHM reaches no
    address at all) and falls back to UDP on 127.0.0.1. At 1000 Hz on six topics, UDP
    with the kernel's default 208 KiB socket buffers lost samples in bursts (make bench,
    docs/bench.md); SHM lost none, hence SHM first and 4 MiB UDP buffers (the kernel caps
    them at net.core.rmem_max / wmem_max). UDP alone with those buffers: 0 lost too, but
    p99 latency 1.46 ms against 0.74 ms.
  - Seen with SHM, not with UDP: after a reader's process is SIGKILLed, a writer that
    still had it matched (until its lease ends) delivered nothing to a new reader in
    about 1 trial of 3. The SIGKILL test therefore gives each harness its own participant.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>loopback_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>local_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="loopback_only" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>local_shm</transport_id>
        <transport_id>loopback_udp</transport_id>
      </userTransports>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
