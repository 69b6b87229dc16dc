"""Process environment for ROS 2 (rclpy / rmw_fastrtps_cpp) that stays on loopback.

No rclpy import here: everything in this module must work before ``rclpy.init`` and in
processes that never load ROS at all (test drivers spawning ROS subprocesses).
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

PACKAGE_NAME = 'susp_ros'
LOOPBACK_PROFILE = 'fastdds_loopback.xml'
RMW = 'rmw_fastrtps_cpp'
# ROS_DOMAIN_ID range accepted by rcl / rmw_fastrtps (port formula limits it to 0..232).
DOMAIN_ID_MIN = 0
DOMAIN_ID_MAX = 232
# ROS_AUTOMATIC_DISCOVERY_RANGE.  SYSTEM_DEFAULT makes rmw_fastrtps use the XML profile as is.
# LOCALHOST (rmw_fastrtps_cpp 8.4.x, participant.cpp) additionally appends its own SHM and a
# UDPv4 transport *without* an interface allowlist to the profile's transports: that opens
# sockets bound to 0.0.0.0 and to every interface address (measured: 0.0.0.0:* and
# <eth0-ip>:* next to the 127.0.0.1 ones) and would route any multicast it is ever asked to
# send out of the real NIC.  With the profile, SYSTEM_DEFAULT binds 127.0.0.1 only.
DISCOVERY_RANGES = ('SYSTEM_DEFAULT', 'LOCALHOST', 'OFF')
DEFAULT_DISCOVERY_RANGE = 'SYSTEM_DEFAULT'
_NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def _check_domain_id(domain_id: int) -> int:
    if isinstance(domain_id, bool) or not isinstance(domain_id, int):
        raise ValueError(f'ROS_DOMAIN_ID must be an int in {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}, '
                         f'got {domain_id!r}')
    if not DOMAIN_ID_MIN <= domain_id <= DOMAIN_ID_MAX:
        raise ValueError(f'ROS_DOMAIN_ID must be in {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}, '
                         f'got {domain_id}')
    return domain_id


def find_config_file(name: str) -> Path:
    """Locate ``config/<name>`` of this package.

    Tries, in order: the source checkout (``<repo>/config/<name>`` next to the ``susp_ros``
    package directory) and the installed colcon package
    (``<prefix>/share/susp_ros/config/<name>`` via ament_index_python).
    Raises FileNotFoundError naming every place tried.
    """
    tried: list[str] = []
    source = Path(__file__).resolve().parents[3] / 'config' / name
    tried.append(str(source))
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        tried.append('ament_index_python (not importable)')
    else:
        try:
            share = Path(get_package_share_directory(PACKAGE_NAME))
        except (PackageNotFoundError, LookupError, ValueError):
            tried.append(f'share/{PACKAGE_NAME}/config/{name} (package not in ament index)')
        else:
            installed = share / 'config' / name
            tried.append(str(installed))
            if installed.is_file():
                return installed
    raise FileNotFoundError(f'config file {name!r} not found; tried: ' + ', '.join(tried))


def check_loopback_profile(path: Path) -> None:
    """Raise RuntimeError unless the Fast DDS profile at ``path`` is loopback-only.

    Checks: parses; a participant profile with is_default_profile="true" and
    useBuiltinTransports=false; every user transport is SHM or a UDPv4 transport whose
    interfaceWhiteList holds only 127.0.0.1; no multicast locator lists; every locator
    address in the participant is 127.0.0.1.
    """
    def fail(why: str) -> None:
        raise RuntimeError(f'Fast DDS profile is not loopback-only ({why}): {path}')

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RuntimeError(f'cannot parse Fast DDS profile ({exc}): {path}') from None
    transports = {}
    for td in root.iter(f'{_NS}transport_descriptor'):
        tid = (td.findtext(f'{_NS}transport_id') or '').strip()
        kind = (td.findtext(f'{_NS}type') or '').strip()
        allow = [a.text.strip() for a in td.iter(f'{_NS}address') if a.text]
        transports[tid] = (kind, allow)
    defaults = [p for p in root.iter(f'{_NS}participant')
                if p.get('is_default_profile', '').lower() == 'true']
    if len(defaults) != 1:
        fail('need exactly one participant profile with is_default_profile="true"')
    rtps = defaults[0].find(f'{_NS}rtps')
    if rtps is None or (rtps.findtext(f'{_NS}useBuiltinTransports') or '').strip() != 'false':
        fail('useBuiltinTransports must be false')
    used = [t.text.strip() for t in rtps.iter(f'{_NS}transport_id') if t.text]
    if not used:
        fail('no userTransports')
    for tid in used:
        kind, allow = transports.get(tid, ('', []))
        if kind == 'SHM':
            continue
        if kind != 'UDPv4' or allow != ['127.0.0.1']:
            fail(f'transport {tid!r} must be UDPv4 with interfaceWhiteList 127.0.0.1 only')
    for tag in ('metatrafficMulticastLocatorList', 'defaultMulticastLocatorList'):
        if rtps.find(f'.//{_NS}{tag}') is not None:
            fail(f'{tag} present')
    for addr in rtps.iter(f'{_NS}address'):
        if (addr.text or '').strip() != '127.0.0.1':
            fail(f'locator address {addr.text!r}')


def _prepend_path(value: str | None, entry: str) -> str:
    parts = [p for p in (value or '').split(os.pathsep) if p and p != entry]
    return os.pathsep.join([entry, *parts])


def ros_env(domain_id: int, base: Mapping[str, str] | None = None, *,
            discovery_range: str = DEFAULT_DISCOVERY_RANGE) -> dict[str, str]:
    """Return an environment for a subprocess running rclpy on the loopback profile.

    ``base`` defaults to ``os.environ``; it is copied, never modified.  The profile is
    checked with :func:`check_loopback_profile` first.  ``discovery_range`` sets
    ROS_AUTOMATIC_DISCOVERY_RANGE (see DEFAULT_DISCOVERY_RANGE for why it is not LOCALHOST).
    """
    _check_domain_id(domain_id)
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f'ROS_AUTOMATIC_DISCOVERY_RANGE must be one of {DISCOVERY_RANGES}, '
                         f'got {discovery_range!r}')
    env = dict(os.environ if base is None else base)
    profile_path = find_config_file(LOOPBACK_PROFILE)
    check_loopback_profile(profile_path)
    profile = str(profile_path)
    env['AMENT_PREFIX_PATH'] = _prepend_path(env.get('AMENT_PREFIX_PATH'), sys.prefix)
    env['RMW_IMPLEMENTATION'] = RMW
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['FASTDDS_DEFAULT_PROFILES_FILE'] = profile
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    # A peer list would add non-loopback unicast peers; the profile is the only source.
    env.pop('ROS_STATIC_PEERS', None)
    # Legacy switch (pre-Iron); harmless but conflicts with the discovery range if set to 0.
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def apply_ros_env(domain_id: int, *, discovery_range: str = DEFAULT_DISCOVERY_RANGE
                  ) -> dict[str, str]:
    """Set the :func:`ros_env` variables in ``os.environ`` of this process.

    Must be called before ``rclpy.init()`` (rmw reads them when the context is created).
    Returns the variables that were set.
    """
    env = ros_env(domain_id, base={}, discovery_range=discovery_range)
    for key in ('ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY'):
        os.environ.pop(key, None)
    env['AMENT_PREFIX_PATH'] = _prepend_path(os.environ.get('AMENT_PREFIX_PATH'), sys.prefix)
    os.environ.update(env)
    return env


__all__ = ['apply_ros_env', 'check_loopback_profile', 'find_config_file', 'ros_env']
