<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14, as shipped with ROS 2 Jazzy / rmw_fastrtps_cpp 8.4.x) profile that keeps every
  DDS packet of a susp_ros process on the loopback interface.

  Load it with (susp_ros.ros.runtime.env.ros_env() / apply_ros_env() set all of these and first check
  this file with check_loopback_profile()):
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp
    FASTRTPS_DEFAULT_PROFILES_FILE=<this file>   (the name Fast DDS 2.14 of the Jazzy wheels reads)
    FASTDDS_DEFAULT_PROFILES_FILE=<this file>    (the name newer Fast DDS releases read)
    ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT   (rmw then uses this profile unchanged)
    ROS_DOMAIN_ID=<per-process-group id>

  What it does (element names checked against share/fastRTPS_profiles.xsd of Fast DDS 2.14):
  * useBuiltinTransports=false: the default UDPv4 transport (all interfaces) and the default SHM
    transport are NOT created; only the two user transports below exist.
  * "udp_loopback": a UDPv4 transport whose interfaceWhiteList holds only 127.0.0.1, so sockets
    are opened/bound on 127.0.0.1 and nothing is sent out of any other interface.
    maxInitialPeersRange=32: an initial peer without a port is expanded to the unicast
    discovery ports of participant ids 0..31 of the domain, so up to 32 participants
    (processes) per domain on this host discover each other without multicast.
  * "shm_local": the shared-memory transport (same-host only, no sockets) for user data.
  * Participant profile "susp_loopback" (is_default_profile="true", so rmw_fastrtps uses it for
    every participant it creates): metatrafficUnicastLocatorList is 127.0.0.1 (port left to the
    RTPS port formula), and initialPeersList is 127.0.0.1.
  * No defaultUnicastLocatorList: user data then goes to each transport's own default locators,
    the SHM segment for a peer on this host and UDP on the whitelisted 127.0.0.1 otherwise.
    (With a defaultUnicastLocatorList of 127.0.0.1 every message went through a UDP loopback
    socket and the SHM transport was never used: py-spy showed UDPTransportInterface::send ->
    sendto under every publish.) All sockets stay bound to 127.0.0.1 (test/test_dds.py).
    Because a metatraffic unicast locator is given and no metatrafficMulticastLocatorList is
    given, Fast DDS does not create its default 239.255.0.1:7400+250*domain multicast discovery
    locator, and the initial peers replace the default multicast peer: discovery is unicast
    over 127.0.0.1 only.  (The xsd requires >= 1 locator inside a locator list, so the
    multicast list is left out rather than written empty.)
  * discovery_config: participants announce themselves every 250 ms (Fast DDS default: 3 s) and
    count a silent peer as gone after 10 s (default: 20 s). A participant that starts while others
    run is otherwise found only at their next periodic announcement: measured 2.5-2.8 s before a
    new process saw an existing subscriber, 0.01-0.26 s with 250 ms (a player that starts
    publishing earlier loses the first messages). The cost: a few small loopback datagrams per
    participant and second.
  * Reliability that keeps up with 1 kHz: a subscriber that falls behind (the recorder takes
    about eleven messages per control period) overflows a shared-memory port queue, and what was
    dropped there is resent only after the writer's next heartbeat, every 3 s by default: a
    plant that ends its run within those 3 s took the last messages with it (measured: the
    tail 0.56 s of one topic of a 3 s run missing). So: writers send heartbeats every 50 ms
    (default profile "susp_writer"), and each SHM segment holds 4 MB with a port queue of 8192
    messages (defaults 512 kB and 512), so a lagging recorder rarely drops at all.
  * Fewer wake-ups of each process's DDS event thread: a writer ignores a reader's NACK of a
    sample for nackSupressionDuration after sending it, and Fast DDS restarts that timer for
    every sample and every reliable reader in another process (ReaderProxy::add_change). At the
    default of 0 it fires at once, so every publish woke the writer's event thread once per such
    reader, and that thread then took the writer's lock from the publishing thread (perf, lock-step
    plant: its dds.ev thread held a sixth of its CPU samples; with 5 ms a tenth). 5 ms is well
    below the 50 ms heartbeat, so a sample lost in a port queue is resent at the next heartbeat
    as before. Lock-step, separate processes: more periods/s (docs/benchmarks.md).
  * Why not ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: with it, rmw_fastrtps_cpp 8.4.x
    (rmw_fastrtps_shared_cpp/src/participant.cpp) appends its own SHM transport and a UDPv4
    transport WITHOUT an interface allowlist to the transports of this profile.  Measured with
    this profile + LOCALHOST: extra sockets bound to 0.0.0.0:<port> and <eth0 address>:<port>
    (per-interface sockets are what Fast DDS uses for multicast sends on that interface), and
    about twice as many sendto() calls (strace, 3 processes, 5 s: 2518 vs 1272).  With SYSTEM_DEFAULT + this profile every socket is bound to 127.0.0.1 and strace
    shows sendto() only to 127.0.0.1 (test/test_dds.py checks the bound addresses).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>shm_local</transport_id>
        <type>SHM</type>
        <segment_size>4194304</segment_size>
        <port_queue_capacity>8192</port_queue_capacity>
      </transport_descriptor>
    </transport_descriptors>

    <data_writer profile_name="susp_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
        <!-- fewer event-thread wake-ups per publish: see the header -->
        <nackSupressionDuration>
          <sec>0</sec>
          <nanosec>5000000</nanosec>
        </nackSupressionDuration>
      </times>
    </data_writer>
    <participant profile_name="susp_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>10</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <avoid_builtin_multicast>true</avoid_builtin_multicast>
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
          <transport_id>udp_loopback</transport_id>
          <transport_id>shm_local</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
