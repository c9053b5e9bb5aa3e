<?xml version="1.0" encoding="UTF-8" ?>
<!--
  orni's Fast DDS profile: the ROS 2 graph is closed to the network (docs/networking.md).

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
  * Each participant announces itself every 0.5 s (Fast DDS default: 3 s).  A new participant
    learns of the existing ones from their next announcement about half the time, so with 3 s
    `orni run`'s probe of its domain saw an idle node after 0.4-2.5 s in 8 of 20 tries; with
    0.5 s, after at most 0.92 s in 20 (docs/faults.md, "A shared ROS_DOMAIN_ID").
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
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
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
