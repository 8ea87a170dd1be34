"""Issue 6, item 4: more than one machine.

Four "hosts", each a network namespace this test creates (and removes, also on failure), with a
veth pair into a bridge that lives in a fifth namespace of the test's own:

    client  10.213.0.1   goal_client.py (sends the RunSweep goal)
    manager 10.213.0.2   rollover_ros.sweep_manager
    gait0   10.213.0.3   rollover_ros.gait_server --index 0
    gait1   10.213.0.4   rollover_ros.gait_server --index 1

Nothing is added to the root namespace: the veth pairs are created inside the namespaces, which
have no route but their /24 and their own loopback (up). Discovery is unicast to the hosts' own
addresses: every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
ROS_STATIC_PEERS=10.213.0.1;...;10.213.0.4. (Jazzy semantics, checked in rcl and
rmw_fastrtps_shared_cpp: with OFF, rcl ignores ROS_STATIC_PEERS and Fast DDS allows no remote
participant at all; with SUBNET, Fast DDS keeps multicast discovery and adds 239.255.0.1 to the
initial peers; with LOCALHOST, multicast locators are cleared and the initial peers are the
static peers plus 127.0.0.1, all unicast.) Each process gets a private /dev/shm (a tmpfs
mounted in the mount namespace `ip netns exec` creates), so Fast DDS shared memory cannot carry
anything between hosts: all traffic between them crosses the veth links as UDP. (Fast DDS would
not use SHM between them anyway: its host id hashes the interfaces' addresses, which differ.)

Verified: every process exits 0 without a traceback; the bag holds every shape exactly once
with the same numbers as the same sweep on one host (loopback, in the root namespace) and as the
core computes them; both gait servers answered. No packet went anywhere else: in every host
namespace the kernel counted no multicast or broadcast packet out or in and no send without a
route (/proc/net/snmp, /proc/net/netstat of the namespace), and, when tcpdump is installed (Debian
package tcpdump), a capture on all interfaces of every host namespace holds only IPv4 packets
between the hosts' addresses and 127.0.0.1 (no ARP: the neighbours are static; IPv6 is off), with
UDP between the manager and each server and the client.

If `ip netns` cannot be used (not root, no iproute2), the test fails and says why: CI runs it.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import time

import pytest

from relutil import CHAIN_RA, CHAIN_RB, assert_same_results, chain_reference, wait_exit, wait_for
from rosutil import PY, ROOT
from test_sweep_manager import Sweep

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

SUBNET = "10.213.0"
HOSTS = {"client": 1, "manager": 2, "gait0": 3, "gait1": 4}
PEERS = ";".join(f"{SUBNET}.{i}" for i in HOSTS.values())
ALLOWED = [f"{SUBNET}.{i}" for i in HOSTS.values()] + ["127.0.0.1"]
# each process mounts its own /dev/shm, then runs the command
PRIVATE_SHM = 'mount -t tmpfs -o size=256m,mode=1777 rollover-test-shm /dev/shm && exec "$0" "$@"'


def sh(*args: str, check: bool = True, timeout: float = 30) -> subprocess.CompletedProcess:
    r = subprocess.run(list(args), capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(args)}: exit {r.returncode}: {r.stderr.strip()}")
    return r


def _our_namespaces(prefix: str) -> list[str]:
    r = sh("ip", "netns", "list", check=False)
    return [line.split()[0] for line in r.stdout.splitlines() if line.startswith(prefix)]


def _remove_stale() -> None:
    """Namespaces of earlier runs of this test whose pytest process is gone (killed mid-test)."""
    for ns in _our_namespaces("rlv6_"):
        m = re.match(r"rlv6_(\d+)_", ns)
        if m and not os.path.exists(f"/proc/{m.group(1)}"):
            _delete_namespace(ns)


def _delete_namespace(ns: str) -> None:
    pids = sh("ip", "netns", "pids", ns, check=False).stdout.split()
    for pid in pids:
        try:
            os.kill(int(pid), signal.SIGKILL)
        except (ProcessLookupError, ValueError):
            pass
    sh("ip", "netns", "del", ns, check=False)


class Net:
    def __init__(self) -> None:
        self.prefix = f"rlv6_{os.getpid()}_"
        self.bridge = self.prefix + "br"
        self.ns = {h: self.prefix + h for h in HOSTS}
        self.created: list[str] = []

    def ip(self, h: str) -> str:
        return f"{SUBNET}.{HOSTS[h]}"

    def setup(self) -> None:
        for ns in [self.bridge, *self.ns.values()]:
            sh("ip", "netns", "add", ns)
            self.created.append(ns)
            # no IPv6 (no router solicitations, DAD or MLD multicasts), loopback up
            sh("ip", "netns", "exec", ns, "sysctl", "-q", "-w", "net.ipv6.conf.all.disable_ipv6=1",
               "net.ipv6.conf.default.disable_ipv6=1")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
        sh("ip", "-n", self.bridge, "link", "add", "br0", "type", "bridge", "stp_state", "0", "mcast_snooping", "0")
        sh("ip", "-n", self.bridge, "link", "set", "br0", "up")
        for h, i in HOSTS.items():
            ns = self.ns[h]
            sh("ip", "-n", self.bridge, "link", "add", f"p{i}", "type", "veth", "peer", "name", "eth0", "netns", ns)
            sh("ip", "-n", ns, "link", "set", "eth0", "address", f"02:13:00:00:00:{i:02x}")
            sh("ip", "-n", self.bridge, "link", "set", f"p{i}", "master", "br0", "up")
            sh("ip", "-n", ns, "addr", "add", f"{self.ip(h)}/24", "dev", "eth0")
            sh("ip", "-n", ns, "link", "set", "eth0", "up")
        for h in HOSTS:                        # static neighbours: no ARP broadcasts
            for o, j in HOSTS.items():
                if o != h:
                    sh("ip", "-n", self.ns[h], "neigh", "replace", self.ip(o), "lladdr", f"02:13:00:00:00:{j:02x}",
                       "dev", "eth0", "nud", "permanent")

    def counters(self, h: str) -> dict[str, int]:
        """The namespace's IP counters (Ip: and IpExt: lines of /proc/net/snmp and netstat)."""
        out = {}
        for f in ("/proc/net/snmp", "/proc/net/netstat"):
            lines = sh("ip", "netns", "exec", self.ns[h], "cat", f).stdout.splitlines()
            for names, values in zip(lines[::2], lines[1::2]):
                kind = names.split(":")[0]
                if kind in ("Ip", "IpExt", "Udp"):
                    for n, v in zip(names.split()[1:], values.split()[1:]):
                        out[f"{kind}.{n}"] = int(v)
        return out

    def teardown(self) -> None:
        for ns in reversed(self.created):
            _delete_namespace(ns)
        left = _our_namespaces(self.prefix)
        assert not left, f"network namespaces left behind: {left}"


@pytest.fixture
def net():
    if os.geteuid() != 0:
        pytest.fail("the multi-host test needs root to create network namespaces (ip netns); CI runs as root")
    if shutil.which("ip") is None:
        pytest.fail("the multi-host test needs iproute2's `ip` (Debian package iproute2)")
    r = sh("ip", "netns", "list", check=False)
    if r.returncode != 0:
        pytest.fail(f"`ip netns` does not work here: {r.stderr.strip()}")
    _remove_stale()
    n = Net()
    try:
        n.setup()
    except Exception:
        n.teardown()
        raise
    try:
        yield n
    finally:
        n.teardown()


def in_ns(net: Net, h: str, *cmd: str) -> list[str]:
    return ["ip", "netns", "exec", net.ns[h], "sh", "-c", PRIVATE_SHM, *cmd]


def test_sweep_across_hosts_equals_one_host(net, procs, ros, tmp_path, domain_id):
    from rollover import bags
    from rollover_interfaces.srv import FindGait

    tcpdump = shutil.which("tcpdump")
    captures = {}
    if tcpdump:
        for h in HOSTS:
            pcap = tmp_path / f"{h}.pcap"
            p = procs.start(f"tcpdump_{h}", ["ip", "netns", "exec", net.ns[h], tcpdump, "-i", "any", "-nn", "-U",
                                             "-w", str(pcap)])
            captures[h] = (p, pcap)
        for h in HOSTS:
            wait_for(lambda h=h: "listening on" in procs.log(f"tcpdump_{h}"), 20, f"tcpdump in {h}")

    env = {"ROS_STATIC_PEERS": PEERS, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    nodes = {
        "gait0": procs.start("ns_gait0", in_ns(net, "gait0", PY, "-m", "rollover_ros.gait_server", "--index", "0"), **env),
        "gait1": procs.start("ns_gait1", in_ns(net, "gait1", PY, "-m", "rollover_ros.gait_server", "--index", "1"), **env),
        "manager": procs.start("ns_manager", in_ns(net, "manager", PY, "-m", "rollover_ros.sweep_manager"), **env),
    }
    bag = tmp_path / "across_hosts"
    client = procs.start("ns_client", in_ns(net, "client", PY, str(ROOT / "tests" / "ros" / "goal_client.py"),
                                            "--bag", str(bag), "--ra", ",".join(map(str, CHAIN_RA)),
                                            "--rb", ",".join(map(str, CHAIN_RB)), "--servers", "2",
                                            "--timeout", "150"), **env)
    rc = wait_exit(client, 180)
    out = procs.log("ns_client")
    assert rc == 0, procs.dump()
    result = json.loads(out.strip().splitlines()[-1])
    assert result["total"] == len(CHAIN_RA) and result["skipped"] == 0 and result["feedback"] > 0, result
    log = wait_for(lambda: (t := procs.log("ns_manager")) and "results per server" in t and t, 20,
                   "the manager's per-server tally")
    tally = dict(re.findall(r"/rollover/(gait_\d)/find_gait: (\d+)", log.split("results per server:")[-1]))
    assert set(tally) == {"gait_0", "gait_1"} and all(int(v) > 0 for v in tally.values()), log

    for h, p in nodes.items():
        p.send_signal(signal.SIGINT)
    for h, p in nodes.items():
        assert wait_exit(p, 30) == 0, procs.dump()
        assert "Traceback" not in procs.log(f"ns_{h}")
    counters = {h: net.counters(h) for h in HOSTS}
    for p, _ in captures.values():
        p.send_signal(signal.SIGINT)
        wait_exit(p, 20)

    # the same bag as on one host: the sweep again, on loopback in the root namespace
    for i in range(2):
        procs.module(f"gait_{i}", "rollover_ros.gait_server", "--index", str(i))
    procs.module("sweep", "rollover_ros.sweep_manager")
    clis = [ros.node.create_client(FindGait, f"/rollover/gait_{i}/find_gait") for i in range(2)]
    ros.spin_until(lambda: all(c.service_is_ready() for c in clis), 40, "the loopback gait servers")
    one_host = tmp_path / "one_host"
    assert Sweep(ros, CHAIN_RA, CHAIN_RB, one_host).wait(timeout=120).result.total == len(CHAIN_RA)
    rows = bags.read_gaits(bag)
    assert len(rows) == len(CHAIN_RA)
    assert_same_results(rows, bags.read_gaits(one_host), what="across hosts vs one host")
    assert_same_results(rows, chain_reference(), what="across hosts vs the core")

    # nothing but unicast between the hosts' own addresses
    for h, c in counters.items():
        for name in ("IpExt.OutMcastPkts", "IpExt.InMcastPkts", "IpExt.OutBcastPkts", "IpExt.InBcastPkts",
                     "Ip.OutNoRoutes", "IpExt.InNoRoutes"):
            assert c[name] == 0, (h, name, c[name])
        assert c["Udp.OutDatagrams"] > 0, (h, c)
    verified = "kernel counters"
    if tcpdump:
        hosts = " or ".join(ALLOWED)
        for h, (_, pcap) in captures.items():
            def count(expr: str, pcap=pcap) -> int:
                r = sh(tcpdump, "-r", str(pcap), "-nn", expr, check=False)
                assert r.returncode == 0, r.stderr
                return len(r.stdout.splitlines())
            total = count("")
            stray = count(f"not (ip and src host ({hosts}) and dst host ({hosts}))")
            assert total > 0 and stray == 0, (h, total, sh(tcpdump, "-r", str(pcap), "-nn", "-c", "20",
                                                        f"not (ip and src host ({hosts}) and dst host ({hosts}))",
                                                        check=False).stdout)
        m = captures["manager"][1]
        for h in ("client", "gait0", "gait1"):     # discovery and data between the manager and each host
            for a, b in ((net.ip(h), net.ip("manager")), (net.ip("manager"), net.ip(h))):
                r = sh(tcpdump, "-r", str(m), "-nn", f"udp and src host {a} and dst host {b}", check=False)
                assert r.stdout.strip(), f"no UDP from {a} to {b}"
        verified += " and tcpdump captures"
    print(f"\n4 hosts (network namespaces), discovery by ROS_STATIC_PEERS={PEERS}; per server: {tally}; "
          f"checked: {verified}; packets to other addresses: 0; multicast: 0")
