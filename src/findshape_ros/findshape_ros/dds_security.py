"""Who can reach the suite: a loopback-only Fast DDS profile for local runs; for SROS2 the
nodes' enclave names, the keystore check, and whether this process's ROS middleware can do
DDS-Security at all.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` only turns multicast discovery off: rmw_fastrtps
still binds its sockets to every interface, and a host that names this one in its
``ROS_STATIC_PEERS`` discovers and commands the fleet (measured; ROS 2's discovery tables
say so too). ``LOOPBACK_PROFILE`` is a Fast DDS XML profile with only the loopback
interface and shared memory as transports; ``scripts/fleet.py`` points
``FASTRTPS_DEFAULT_PROFILES_FILE`` at it for local runs.

The pip Fast DDS wheels are built without the DDS-Security plugins (``HAVE_SECURITY 0``:
no ``builtin.PKI-DH`` authentication, no ``builtin.AES-GCM-GMAC`` crypto in
``libfastrtps``), and ``rmw_fastrtps_cpp`` then refuses to create a node with
``ROS_SECURITY_ENABLE=true`` ("This Fast DDS version doesn't have the security libraries").
``middleware_security()`` tells that before anything starts: it asks rclpy for the rmw
implementation (which loads it into this process) and looks for the plugin's name in the
DDS library the process has mapped, a ~50 ms read. See docs/ros.md, "Security".
"""

from __future__ import annotations

import mmap
import os
from pathlib import Path

LOOPBACK_PROFILE = Path(__file__).with_name("data") / "fastdds_localhost.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
ENCLAVE_ROOT = "/findshape"
# what `ros2 security create_enclave` writes into <keystore>/enclaves/<enclave>/
ENCLAVE_FILES = (
    "cert.pem",
    "key.pem",
    "identity_ca.cert.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
)


def uses_fast_dds(environ) -> bool:
    """Whether ``RMW_IMPLEMENTATION`` names Fast DDS (or is unset: Jazzy's default)."""
    return environ.get("RMW_IMPLEMENTATION", "").strip() in (
        "",
        "rmw_fastrtps_cpp",
        "rmw_fastrtps_dynamic_cpp",
    )


def enclave(name: str) -> str:
    """The stable enclave of a suite process: ``/findshape/sim``, ``/findshape/policy``…"""
    return f"{ENCLAVE_ROOT}/{name}"


def missing_enclaves(keystore: str | os.PathLike, names) -> list[str]:
    """The enclaves of ``names`` that ``keystore`` lacks (or holds incompletely)."""
    root = Path(keystore) / "enclaves"
    missing = []
    for name in names:
        folder = root / enclave(name).lstrip("/")
        if not all((folder / f).is_file() for f in ENCLAVE_FILES):
            missing.append(enclave(name))
    return missing


def _mapped_libraries() -> list[str]:
    try:
        with open("/proc/self/maps") as f:
            paths = {line.rsplit(None, 1)[-1] for line in f if "/" in line}
    except OSError:
        return []
    return sorted(p for p in paths if ".so" in p.rsplit("/", 1)[-1])


def _contains(path: str, needle: bytes) -> bool:
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
        return m.find(needle) >= 0


def middleware_security() -> tuple[bool | None, str]:
    """(True, detail) where the middleware has DDS-Security, (False, detail) where it has
    not, (None, detail) where this cannot tell (the node start will, under Enforce)."""
    from rclpy.utilities import get_rmw_implementation_identifier

    impl = get_rmw_implementation_identifier()  # loads the rmw and its DDS library
    libs = _mapped_libraries()
    for path in libs:
        base = path.rsplit("/", 1)[-1]
        if base.startswith(("libfastrtps.so", "libfastdds.so")):
            try:
                has = _contains(path, b"PKI-DH")
            except (OSError, ValueError) as e:
                return None, f"{impl}: cannot read {path}: {e}"
            what = (
                "has the DDS-Security plugins"
                if has
                else "built without the DDS-Security plugins (no PKI-DH authentication), "
                "as the pip Fast DDS wheels are"
            )
            return has, f"{impl} with {path}: {what}"
        if base.startswith("libddsc.so"):  # Cyclone DDS: the plugins are libraries beside it
            folder = Path(path).parent
            has = any(folder.glob("libdds_security_auth*"))
            return has, f"{impl} with {path}: " + (
                "has the DDS-Security plugins" if has else "no libdds_security_auth beside it"
            )
    return None, f"{impl}: its DDS library is not one this check knows"
