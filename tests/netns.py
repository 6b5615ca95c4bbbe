"""Simulated hosts for the tests: Linux network namespaces on one bridge, each with an
address of its own (10.77.0.1, .2, ...; nothing is added outside the namespaces) and its
own /dev/shm, so that, like real hosts, they share no memory and talk only over the link.
The bridge sits in a namespace of its own, where a host's cable can be pulled."""
import os
import shutil
import signal
import subprocess

import pytest

SUBNET = "10.77.0"
MULTICAST = "224.0.0.0/4"


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


class Hosts:
    def __init__(self, count: int):
        tag = f"vsr{os.getpid() % 100000}"
        self.switch = f"{tag}sw"
        self.names = [f"{tag}h{i}" for i in range(count)]

    def address(self, i: int) -> str:
        return f"{SUBNET}.{i + 1}"

    def __enter__(self):
        if shutil.which("ip") is None or shutil.which("tc") is None:
            pytest.skip("no simulated hosts: iproute2 (ip, tc) is not installed")
        made = _ip("netns", "add", self.switch, check=False)
        if made.returncode != 0:
            pytest.skip(f"no simulated hosts: network namespaces cannot be made here ({made.stderr.strip()})")
        try:
            _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.switch, "link", "set", "br0", "up")
            for i, name in enumerate(self.names):
                _ip("netns", "add", name)
                _ip("link", "add", f"p{i}", "netns", self.switch, "type", "veth", "peer", "name", "eth0",
                    "netns", name)
                _ip("-n", self.switch, "link", "set", f"p{i}", "master", "br0", "up")
                _ip("-n", name, "addr", "add", f"{self.address(i)}/24", "dev", "eth0")
                _ip("-n", name, "link", "set", "eth0", "up")
                _ip("-n", name, "link", "set", "lo", "up")
                _ip("-n", name, "route", "add", MULTICAST, "dev", "eth0")
        except subprocess.CalledProcessError as error:
            self.__exit__()
            pytest.fail(f"making the simulated hosts failed: {error.cmd}: {error.stderr}")
        return self

    def __exit__(self, *exc):
        """Kills what still runs in the namespaces, then removes them (and their links)."""
        for name in self.names + [self.switch]:
            for pid in _ip("netns", "pids", name, check=False).stdout.split():
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except ProcessLookupError:
                    pass
            _ip("netns", "del", name, check=False)

    def command(self, i: int, args: list[str]) -> list[str]:
        """`args` run on host i, with a /dev/shm of its own."""
        return ["ip", "netns", "exec", self.names[i], "sh", "-c",
                'mount -t tmpfs vsr-shm /dev/shm && exec "$@"', "sh", *args]

    def cut(self, i: int, connected: bool = False) -> None:
        """Pulls host i's cable out of the switch (or back in)."""
        _ip("-n", self.switch, "link", "set", f"p{i}", "up" if connected else "down")

    def drop_multicast(self) -> None:
        """Every host drops the multicast it sends, as many clusters' networks do (turning
        multicast off on the link does not stop Fast DDS, which sends it anyway). A tc
        filter takes it off eth0 into a link whose other end is down, where it is lost:
        the kernels here have tc's u32 and mirred, not its drop action."""
        for name in self.names:
            _ip("-n", name, "link", "add", "sink", "type", "veth", "peer", "name", "sink_end")
            _ip("-n", name, "link", "set", "sink", "up")
            for tc in (["qdisc", "add", "dev", "eth0", "clsact"],
                       ["filter", "add", "dev", "eth0", "egress", "protocol", "ip", "u32", "match", "ip", "dst",
                        MULTICAST, "action", "mirred", "egress", "redirect", "dev", "sink"]):
                subprocess.run(["ip", "netns", "exec", name, "tc", *tc], check=True, capture_output=True)

    def multicast_dropped(self) -> int:
        """Packets the hosts' multicast filters dropped."""
        dropped = 0
        for name in self.names:
            shown = subprocess.run(["ip", "netns", "exec", name, "tc", "-s", "filter", "show", "dev", "eth0",
                                    "egress"], capture_output=True, text=True, check=True).stdout
            words = shown.split()
            dropped += sum(int(words[k - 1]) for k, word in enumerate(words) if word == "pkt")
        return dropped
