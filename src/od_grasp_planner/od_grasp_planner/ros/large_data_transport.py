"""A Fast DDS profile for publishers of depth clouds (~0.8 MB): shared memory with 8 MB segments.

Fast DDS's default shared-memory segment (512 KB) is smaller than a cloud, so a cloud goes out as
UDP fragments on loopback, and with the default 208 KB socket buffer a best-effort cloud is lost
whenever the receiver is not scheduled in time: playing 9 clouds at 2 Hz on this loaded 2-core
machine, a subscriber received 1-5 of them; with this profile in the publishing process, 9 of 9
(2026-12-16; the subscriber needs nothing). The profile keeps every transport on this machine:
shared memory, and UDP bound to 127.0.0.1 only. Discovery announces a participant 10 times at
0.1 s (Fast DDS: 5) and then every 1 s (3 s): a replay graph's nodes were seen by the bring-up's
probe about 2 s after they were ready, and od-bringup --replay waited 3.7-4.0 s for a graph up
in 1.6 s; with these settings 1.5-2.0 s (idle machine, 2026-12-16). ``use_large_data_profile()`` sets
FASTRTPS_DEFAULT_PROFILES_FILE for this process (before rclpy.init) unless the user set one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

PROFILE_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>od_shm_large</transport_id>
      <type>SHM</type>
      <segment_size>8388608</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>od_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="od_grasp_large_data" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>od_shm_large</transport_id>
        <transport_id>od_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements><count>10</count><period><nanosec>100000000</nanosec></period></initialAnnouncements>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""
ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"


def use_large_data_profile() -> Path | None:
    """Point this process's Fast DDS at the profile (written once per user to the temp dir); returns
    its path, or None when FASTRTPS_DEFAULT_PROFILES_FILE was already set."""
    if os.environ.get(ENV):
        return None
    path = Path(tempfile.gettempdir()) / f"od_grasp_fastdds_large_data_{os.getuid()}.xml"
    if not path.exists() or path.read_text() != PROFILE_XML:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(PROFILE_XML)
        tmp.replace(path)
    os.environ[ENV] = str(path)
    return path
