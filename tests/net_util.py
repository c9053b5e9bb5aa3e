"""Sockets of processes, read from /proc (and ``ss`` as a cross-check), and throw-away network
namespaces on a veth pair (tests/test_net_closed.py)."""
from __future__ import annotations

import ipaddress
import os
import re
import shutil
import socket
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

_TCP_STATES = {1: "ESTAB", 2: "SYN-SENT", 3: "SYN-RECV", 4: "FIN-WAIT-1", 5: "FIN-WAIT-2", 6: "TIME-WAIT",
               7: "CLOSE", 8: "CLOSE-WAIT", 9: "LAST-ACK", 10: "LISTEN", 11: "CLOSING"}


@dataclass(frozen=True)
class Sock:
    proto: str          # udp, udp6, tcp, tcp6, raw, raw6
    local: str          # address
    port: int
    remote: str
    rport: int
    state: str
    pid: int
    comm: str

    @property
    def loopback(self) -> bool:
        return ipaddress.ip_address(self.local).is_loopback

    def __str__(self) -> str:
        peer = "" if self.rport == 0 and self.remote in ("0.0.0.0", "::") else f" -> {self.remote}:{self.rport}"
        return f"{self.comm}[{self.pid}] {self.proto} {self.local}:{self.port}{peer} {self.state}"


def _addr(hexaddr: str) -> str:
    raw = bytes.fromhex(hexaddr)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, struct.pack("<I", int(hexaddr, 16)))
    # /proc prints IPv6 as four host-order 32-bit words
    words = struct.unpack(">4I", raw)
    return socket.inet_ntop(socket.AF_INET6, struct.pack("<4I", *words))


def _inodes(pid: int) -> "set[str]":
    out = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return out
    for fd in fds:
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            out.add(link[8:-1])
    return out


def _comm(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return "?"


def sockets_of(pid: int) -> "list[Sock]":
    """Every IP socket process ``pid`` holds (in its own network namespace), from /proc."""
    inodes = _inodes(pid)
    out = []
    if not inodes:
        return out
    comm = _comm(pid)
    for proto in ("udp", "udp6", "tcp", "tcp6", "raw", "raw6"):
        try:
            lines = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) < 10 or f[9] not in inodes:
                continue
            lip, lport = f[1].split(":")
            rip, rport = f[2].split(":")
            st = int(f[3], 16)
            state = _TCP_STATES.get(st, str(st)) if proto.startswith("tcp") else ("UNCONN" if st == 7 else "ESTAB")
            out.append(Sock(proto, _addr(lip), int(lport, 16), _addr(rip), int(rport, 16), state, pid, comm))
    return out


def children(pid: int) -> "list[int]":
    """``pid`` and all its descendants (from /proc/*/stat)."""
    parent = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        parent[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
    tree, todo = [], [pid]
    while todo:
        p = todo.pop()
        tree.append(p)
        todo += [c for c, pp in parent.items() if pp == p]
    return tree


def ss_sockets(netns: "str | None" = None) -> "dict[int, set[tuple[str, int]]]":
    """``ss -Hanup`` + ``ss -Hantp`` (in ``netns``): pid -> {(local address, port)}."""
    pre = ["ip", "netns", "exec", netns] if netns else []
    out: "dict[int, set]" = {}
    for flag in ("-Hanup", "-Hantp"):
        r = subprocess.run([*pre, "ss", flag], capture_output=True, text=True, timeout=30)
        for line in r.stdout.splitlines():
            f = line.split()
            m = re.findall(r"pid=(\d+),", line)
            if len(f) < 5 or not m:
                continue
            local = f[3]            # one protocol per call: no Netid column (State Recv-Q Send-Q Local Peer)
            host, _, port = local.rpartition(":")
            host = host.strip("[]").split("%")[0]
            for pid in m:
                out.setdefault(int(pid), set()).add((host, int(port)))
    return out


# ---------------------------------------------------------------------------------------------
# two "hosts": network namespaces on a veth pair
def netns_capability() -> "str | None":
    """None if this process can make network namespaces, else why not (one line)."""
    if os.geteuid() != 0:
        return "not root: network namespaces need CAP_SYS_ADMIN / CAP_NET_ADMIN"
    if shutil.which("ip") is None:
        return "no `ip` (iproute2) on PATH"
    name = f"orni-probe-{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", name], capture_output=True, text=True)
    if r.returncode != 0:
        return f"`ip netns add` refused here ({r.stderr.strip()[:120]})"
    subprocess.run(["ip", "netns", "del", name], capture_output=True)
    return None


class TwoHosts:
    """Namespaces ``a`` and ``b`` joined by a veth pair (10.<x>.<y>.1 and .2/24), each with its own
    loopback.  Unique names per test run; :meth:`close` removes both (and the veth with them),
    also if the test failed.  Namespaces left by a killed run whose pid is gone are removed first."""

    PREFIX = "orni15"

    def __init__(self, tag: str):
        self._gc()
        pid = os.getpid()
        self.a, self.b = f"{self.PREFIX}-{tag}-a-{pid}", f"{self.PREFIX}-{tag}-b-{pid}"
        k = (pid * 7 + sum(map(ord, tag))) % 250
        self.ip_a, self.ip_b = f"10.215.{k}.1", f"10.215.{k}.2"
        va, vb = f"o15a{pid % 100000}{tag[:1]}", f"o15b{pid % 100000}{tag[:1]}"
        self.created = []
        try:
            for ns in (self.a, self.b):
                self._ip("netns", "add", ns)
                self.created.append(ns)
            self._ip("link", "add", va, "type", "veth", "peer", "name", vb)
            self._ip("link", "set", va, "netns", self.a)
            self._ip("link", "set", vb, "netns", self.b)
            for ns, dev, addr in ((self.a, va, self.ip_a), (self.b, vb, self.ip_b)):
                self._ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
                self._ip("-n", ns, "link", "set", dev, "up")
                self._ip("-n", ns, "link", "set", "lo", "up")
        except Exception:
            self.close()
            raise

    @staticmethod
    def _ip(*args):
        r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
        if r.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")
        return r.stdout

    @classmethod
    def _gc(cls):
        r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
        for line in r.stdout.splitlines():
            name = line.split()[0] if line.split() else ""
            m = re.fullmatch(rf"{cls.PREFIX}-\w+-[ab]-(\d+)", name)
            if m and not Path(f"/proc/{m.group(1)}").exists():
                subprocess.run(["ip", "netns", "del", name], capture_output=True)

    def exec_prefix(self, ns: str, private_shm: bool = False) -> list:
        """Command prefix running in namespace ``ns``; ``private_shm``: its own empty /dev/shm (a
        second host shares no shared-memory segment with this one)."""
        pre = ["ip", "netns", "exec", ns]
        if private_shm:
            pre += ["unshare", "--mount", "--propagation", "private", "sh", "-c",
                    'mount -t tmpfs -o size=64m orni-shm /dev/shm && exec "$@"', "sh"]
        return pre

    def udp_datagrams(self, ns: str) -> "tuple[int, int]":
        """(InDatagrams, OutDatagrams) of namespace ``ns`` (its /proc/net/snmp)."""
        out = subprocess.run(["ip", "netns", "exec", ns, "cat", "/proc/net/snmp"], capture_output=True,
                             text=True, timeout=30).stdout.splitlines()
        udp = [ln.split() for ln in out if ln.startswith("Udp:")]
        hdr, val = udp[0], udp[1]
        d = dict(zip(hdr[1:], map(int, val[1:])))
        return d["InDatagrams"], d["OutDatagrams"]

    def close(self):
        for ns in (self.a, self.b):
            # whatever still runs in these namespaces was started by this test: stop it, by pid
            r = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
            for pid in r.stdout.split():
                try:
                    os.kill(int(pid), 9)
                except (OSError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
