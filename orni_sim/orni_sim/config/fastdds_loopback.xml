<?xml version="1.0" encoding="UTF-8" ?>
<!--
  orni's Fast DDS profile: the ROS 2 graph is closed to the network (README "Networking").

  Applied by orni_sim.ros.network (FASTDDS_DEFAULT_PROFILES_FILE) to every orni process, together with
  ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, unless you chose otherwise (ORNI_DDS=open, your own
  profile, your own discovery range).  SYSTEM_DEFAULT matters: under LOCALHOST rmw_fastrtps appends
  a UDPv4 transport of its own, with no interface whitelist, to the transports of this profile,
  and that transport binds two sender sockets on 0.0.0.0 and on the external address.

  * UDPv4 only on 127.0.0.1 (every input and output socket binds 127.0.0.1), shared memory for the
    data between processes on this host; no builtin transports.
  * Discovery as ROS's LOCALHOST does it, but here: metatraffic unicast on 127.0.0.1, no multicast
    locator (a non-empty unicast list stops Fast DDS from adding the default multicast one), the
    initial peer 127.0.0.1, and up to 32 participants (processes) on this host (rmw_fastrtps's
    LOCALHOST uses 32 as well; the Fast DDS default is 4).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>orni_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>orni_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="orni_loopback" is_default_profile="true">
      <rtps>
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
        <userTransports>
          <transport_id>orni_udp_loopback</transport_id>
          <transport_id>orni_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
