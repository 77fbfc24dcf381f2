"""Who can reach a fleet that scripts/fleet.py starts with no ROS variables set.

By default fleet.py and its nodes run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
Fast DDS on the loopback interface only (and say so); ``--network`` opens discovery to the
subnet (with a warning); ``--secure`` on a middleware without DDS-Security exits 3 in one
line instead of starting unsecured.

What one machine can show: a participant with LOCALHOST on the same domain sees the fleet.
A plain SUBNET participant *on the same machine* sees it too (rmw_fastrtps on Jazzy: same
host, loopback unicast and shared memory; measured, and what ROS 2 documents), so that
cannot tell. The test stands in for another host with a SUBNET participant whose Fast DDS
may use only this machine's non-loopback address, and that names this machine in
ROS_STATIC_PEERS (a host that knows where the fleet runs): it discovers a ``--network``
fleet within a second and a default one not at all. (With LOCALHOST alone, without the
loopback-only profile, it found the fleet in 0.05 s.) Where there is no such address, or
that stand-in cannot even find the networked fleet, that part is skipped; the nodes'
environment is checked everywhere.
"""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
import signal
import socket
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from rclpy.node import Node
from rosfleet_util import ROOT, fresh_namespace, ros_context, spin_until

from findshape_ros.dds_security import LOOPBACK_PROFILE

FLEET = ROOT / "scripts" / "fleet.py"
PROBE = Path(__file__).with_name("discovery_probe.py")
DOMAIN = os.environ["ROS_DOMAIN_ID"]  # conftest: random, this process LOCALHOST


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


def _bare_env(**extra: str) -> dict[str, str]:
    """This environment without any ROS or DDS variable (as a user's shell has them)."""
    prefixes = ("ROS_", "RMW_", "FASTRTPS_", "FASTDDS_", "CYCLONEDDS_")
    env = {k: v for k, v in os.environ.items() if not k.startswith(prefixes)}
    return dict(env, PYTHONUNBUFFERED="1", **extra)


def _load_fleet():
    spec = importlib.util.spec_from_file_location("fleet_script", FLEET)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _start(ns: str, *args: str) -> subprocess.Popen:
    cmd = [
        sys.executable,
        str(FLEET),
        "--nodes",
        "sim",
        "--namespace",
        ns,
        "--episodes",
        "0",
        "--domain-id",
        DOMAIN,
        "--quiet",
        "--timeout",
        "150",
        *args,
    ]
    return subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=_bare_env()
    )


def _read_until(proc: subprocess.Popen, needle: str) -> list[str]:
    lines = []
    for line in proc.stdout:  # fleet.py's own --timeout bounds this
        lines.append(line)
        if needle in line:
            return lines
    raise AssertionError("".join(lines))


def _child_pid(ns: str) -> int:
    out = subprocess.run(["pgrep", "-f", f"__ns:={ns} "], capture_output=True, text=True)
    pids = [int(p) for p in out.stdout.split()]
    assert len(pids) == 1, out
    return pids[0]


def _proc_env(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(item.decode(errors="replace").partition("=")[::2] for item in raw if item)


def _other_address() -> str | None:
    """An IPv4 address of an up, non-loopback interface of this machine."""
    for name in sorted(os.listdir("/sys/class/net")):
        try:
            up = Path(f"/sys/class/net/{name}/operstate").read_text().strip() == "up"
        except OSError:
            continue
        if name == "lo" or not up:
            continue
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:  # SIOCGIFADDR
                packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name[:15].encode()))
            except OSError:
                continue
        address = socket.inet_ntoa(packed[20:24])
        if not address.startswith("127."):
            return address
    return None


@pytest.fixture(scope="module")
def fleets():
    """Two sims through fleet.py on one domain: one default (local), one --network."""
    local_ns, net_ns = fresh_namespace("local"), fresh_namespace("net")
    local, net = _start(local_ns), _start(net_ns, "--network")
    try:
        heads = {
            "local": _read_until(local, "waiting for an instruction"),
            "net": _read_until(net, "waiting for an instruction"),
        }
        yield SimpleNamespace(local_ns=local_ns, net_ns=net_ns, heads=heads, local=local, net=net)
    finally:
        outs = []
        for proc in (local, net):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                outs.append(proc.communicate(timeout=30)[0])
            except subprocess.TimeoutExpired:
                proc.kill()
                outs.append(proc.communicate()[0])
    for proc, out in zip((local, net), outs, strict=True):
        assert proc.returncode == 0 and "Traceback" not in out, out


def test_default_fleet_is_local_and_says_so(fleets):
    first = fleets.heads["local"][0]
    assert first.startswith(
        "network: this machine only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, Fast DDS "
        f"on loopback only, ROS_DOMAIN_ID={DOMAIN})"
    ), first
    env = _proc_env(_child_pid(fleets.local_ns))
    assert env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
    assert env.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(LOOPBACK_PROFILE)
    assert env.get("ROS_DOMAIN_ID") == DOMAIN
    assert "ROS_SECURITY_ENABLE" not in env
    cmdline = Path(f"/proc/{_child_pid(fleets.local_ns)}/cmdline").read_bytes().split(b"\0")
    assert b"--enclave" in cmdline and b"/findshape/sim" in cmdline
    assert b"accept_actions_from:=policy" in cmdline
    # a LOCALHOST participant on the same domain (this test process) sees its topics
    node = Node("local_watcher")
    try:
        status = f"{fleets.local_ns}/status"
        assert spin_until([node], lambda: status in dict(node.get_topic_names_and_types()), 20)
    finally:
        node.destroy_node()


def test_network_flag_warns_and_opens_discovery(fleets):
    first = fleets.heads["net"][0]
    assert first.startswith(
        "WARNING: network discovery (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET,"
        f" ROS_DOMAIN_ID={DOMAIN}): anyone on this network using domain "
        f"{DOMAIN} can read and command the fleet"
    ), first
    env = _proc_env(_child_pid(fleets.net_ns))
    assert env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "SUBNET"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in env
    assert env.get("ROS_DOMAIN_ID") == DOMAIN


def test_a_participant_on_another_address_sees_only_the_networked_fleet(fleets, tmp_path):
    address = _other_address()
    if address is None:
        pytest.skip("no non-loopback IPv4 interface to stand in for another host")
    profile = tmp_path / "other_host.xml"
    profile.write_text(f"""<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>other_host</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>{address}</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="other_host" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>other_host</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
""")
    env = _bare_env(
        ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
        ROS_DOMAIN_ID=DOMAIN,
        ROS_STATIC_PEERS=address,  # it knows where the fleets run
        FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
    )
    # until it finds the networked fleet, then 3 s more (a participant announcement period)
    out = subprocess.run(
        [
            sys.executable,
            str(PROBE),
            "--seconds",
            "30",
            "--grace",
            "3",
            "--until",
            fleets.net_ns,
            fleets.local_ns,
            fleets.net_ns,
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=90,
    )
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    if seen[fleets.net_ns] is None:
        pytest.skip(
            f"a participant bound to {address} finds no fleet at all here (no "
            "multicast on that interface?); only the environment is checked"
        )
    assert seen[fleets.local_ns] is None, seen


def test_secure_without_dds_security_says_so_and_starts_nothing(tmp_path):
    from findshape_ros.dds_security import middleware_security

    if middleware_security()[0] is not False:
        pytest.skip("this middleware may have DDS-Security: the refusal is not what it does")
    ns = fresh_namespace("sec")
    proc = subprocess.run(
        [
            sys.executable,
            str(FLEET),
            "--nodes",
            "sim",
            "--namespace",
            ns,
            "--secure",
            str(tmp_path / "keystore"),
            "--timeout",
            "60",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=_bare_env(),
        timeout=60,
    )
    assert proc.returncode == 3, proc.stdout + proc.stderr
    errors = proc.stderr.strip().splitlines()
    assert len(errors) == 1 and "DDS-Security" in errors[0], proc.stderr
    assert "not starting unsecured" in errors[0]
    assert "starting sim" not in proc.stdout
    assert not subprocess.run(["pgrep", "-f", f"__ns:={ns}"], capture_output=True).stdout


@pytest.mark.parametrize(
    ("argv", "environ", "expect_range", "warns"),
    [
        ([], {}, "LOCALHOST", False),
        (["--network"], {}, "SUBNET", True),
        ([], {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, "SUBNET", True),  # explicit opt-in
        ([], {"ROS_AUTOMATIC_DISCOVERY_RANGE": "localhost"}, "LOCALHOST", False),
        ([], {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}, "SYSTEM_DEFAULT", True),
        (
            [],
            {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_LOCALHOST_ONLY": "1"},
            "LOCALHOST",
            False,
        ),
        (["--network"], {"ROS_LOCALHOST_ONLY": "1"}, "SUBNET", True),
    ],
)
def test_ros_environment(argv, environ, expect_range, warns):
    fleet = _load_fleet()
    args = fleet.build_parser().parse_args([*argv, "--domain-id", "7"])
    env, line = fleet.ros_environment(args, environ)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == expect_range
    assert env["ROS_DOMAIN_ID"] == "7"
    assert line.startswith("WARNING: network discovery") == warns, line
    assert ("anyone on this network using domain 7" in line) == warns
    if "--network" in argv and "ROS_LOCALHOST_ONLY" in environ:
        assert env["ROS_LOCALHOST_ONLY"] is None  # removed for the nodes
    loopback = env.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(LOOPBACK_PROFILE)
    assert loopback == (expect_range == "LOCALHOST")
    assert ("Fast DDS on loopback only" in line) == loopback


@pytest.mark.parametrize(
    "environ",
    [
        {"ROS_STATIC_PEERS": "192.168.0.9"},  # the user wants those hosts in
        {"FASTRTPS_DEFAULT_PROFILES_FILE": "/my/profile.xml"},  # theirs wins
        {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"},
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"},
    ],
)
def test_loopback_profile_only_where_it_fits(environ):
    fleet = _load_fleet()
    env, line = fleet.ros_environment(fleet.build_parser().parse_args([]), environ)
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in env
    assert line.startswith("network: this machine only") and "loopback" not in line
    if "ROS_STATIC_PEERS" in environ:
        assert "ROS_STATIC_PEERS=192.168.0.9" in line


def test_ros_environment_refuses_bad_values():
    fleet = _load_fleet()
    with pytest.raises(ValueError, match=r"accepted 0\.\.232"):
        fleet.ros_environment(fleet.build_parser().parse_args(["--domain-id", "300"]), {})
    with pytest.raises(ValueError, match="ROS_AUTOMATIC_DISCOVERY_RANGE='LAN'"):
        fleet.ros_environment(
            fleet.build_parser().parse_args([]), {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LAN"}
        )
    args = fleet.build_parser().parse_args([])
    assert fleet.security_environment(args, {}) is None
    with pytest.raises(ValueError, match="needs a keystore"):
        fleet.security_environment(args, {"ROS_SECURITY_ENABLE": "true"})
    sec = fleet.security_environment(fleet.build_parser().parse_args(["--secure", "ks"]), {})
    assert sec["ROS_SECURITY_STRATEGY"] == "Enforce" and sec["ROS_SECURITY_ENABLE"] == "true"
    assert Path(sec["ROS_SECURITY_KEYSTORE"]).is_absolute()
