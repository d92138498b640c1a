#!/usr/bin/python3
"""A mobile link on loopback, without netem (this kernel's tc has tbf and htb
only): a network namespace, "marion-link", joined to the host by two TUN
devices whose packets a small forwarder in this process carries across,
holding each for half the round trip and dropping the profile's share; tbf on
each TUN limits the rate each way, with a queue of --queue-ms at that rate
(a mobile network's buffer). Packets, not a TCP proxy: the server's and the
browser's own TCP see the delay, the loss and the queue, so their socket
buffers, congestion control and retransmissions are what a phone would get.

    sudo /usr/bin/python3 bench/link/shaped_link.py --profile poor-4g -- \\
        ip netns exec marion-link curl http://10.77.0.1:8080/healthz

The host end is 10.77.0.1 (serve there), the namespace's 10.77.0.2. The
command runs with the link up (prefix it with `ip netns exec marion-link` to
run it on the phone's side); everything is torn down when it ends.
"""
import argparse
import collections
import contextlib
import fcntl
import os
import random
import select
import struct
import subprocess
import sys
import threading
import time

# Name: (round trip in ms, rate in Mbit/s each way (0: unlimited), loss).
PROFILES = {
    "lan": (0.0, 0.0, 0.0),
    "good-4g": (20.0, 20.0, 0.0),
    "poor-4g": (80.0, 5.0, 0.01),
    "3g": (150.0, 1.5, 0.0),
}
NAMESPACE = "marion-link"
HOST_IP = "10.77.0.1"
PHONE_IP = "10.77.0.2"
TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000


def run(*command, check=True):
    return subprocess.run(command, check=check, capture_output=True, text=True)


def open_tun(name):
    fd = os.open("/dev/net/tun", os.O_RDWR)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    os.set_blocking(fd, False)
    return fd


class Forwarder(threading.Thread):
    """Carries packets between the two TUN devices: each held `delay_s`, a
    share `loss` dropped at random, in order."""

    def __init__(self, host_fd, phone_fd, delay_s, loss, seed=1):
        super().__init__(daemon=True)
        self.ends = {host_fd: phone_fd, phone_fd: host_fd}
        self.delay_s = delay_s
        self.loss = loss
        self.random = random.Random(seed)
        self.queues = {host_fd: collections.deque(), phone_fd: collections.deque()}
        self.stopping = threading.Event()
        self.counts = {"forwarded": 0, "dropped": 0}

    def run(self):
        fds = list(self.ends)
        while not self.stopping.is_set():
            now = time.monotonic()
            due = [q[0][0] for q in self.queues.values() if q]
            timeout = max(0.0, min(due) - now) if due else 0.05
            readable, _, _ = select.select(fds, [], [], min(timeout, 0.05))
            now = time.monotonic()
            for fd in readable:
                while True:
                    try:
                        packet = os.read(fd, 65536)
                    except BlockingIOError:
                        break
                    if self.loss and self.random.random() < self.loss:
                        self.counts["dropped"] += 1
                        continue
                    self.queues[fd].append((now + self.delay_s, packet))
            for fd, queue in self.queues.items():
                while queue and queue[0][0] <= now:
                    _, packet = queue.popleft()
                    with contextlib.suppress(BlockingIOError, OSError):
                        os.write(self.ends[fd], packet)
                        self.counts["forwarded"] += 1

    def stop(self):
        self.stopping.set()
        self.join(timeout=2)


def shape(device, mbit, queue_ms, namespace=None):
    """tbf on `device`'s egress: `mbit` Mbit/s, a burst of two full packets
    (a 4G scheduler's grant), a queue of `queue_ms` at that rate."""
    prefix = ["ip", "netns", "exec", namespace] if namespace else []
    rate = f"{mbit}mbit"
    run(*prefix, "tc", "qdisc", "replace", "dev", device, "root", "tbf", "rate", rate,
        "burst", "3200", "latency", f"{queue_ms}ms")


@contextlib.contextmanager
def shaped_link(profile, queue_ms=100.0):
    rtt_ms, mbit, loss = PROFILES[profile]
    run("ip", "netns", "del", NAMESPACE, check=False)
    run("ip", "link", "del", "mlhost", check=False)
    run("ip", "netns", "add", NAMESPACE)
    host_fd = open_tun("mlhost")
    phone_fd = open_tun("mlphone")
    forwarder = None
    try:
        run("ip", "link", "set", "mlphone", "netns", NAMESPACE)
        run("ip", "addr", "add", HOST_IP, "peer", PHONE_IP, "dev", "mlhost")
        run("ip", "link", "set", "mlhost", "up")
        ns = ["ip", "netns", "exec", NAMESPACE]
        run(*ns, "ip", "link", "set", "lo", "up")
        run(*ns, "ip", "addr", "add", PHONE_IP, "peer", HOST_IP, "dev", "mlphone")
        run(*ns, "ip", "link", "set", "mlphone", "up")
        if mbit > 0:
            shape("mlhost", mbit, queue_ms)             # down to the phone
            shape("mlphone", mbit, queue_ms, NAMESPACE)  # up from it
        forwarder = Forwarder(host_fd, phone_fd, rtt_ms / 2000.0, loss)
        forwarder.start()
        yield {"profile": profile, "rtt_ms": rtt_ms, "mbit": mbit, "loss": loss,
               "queue_ms": queue_ms, "host": HOST_IP, "phone": PHONE_IP,
               "namespace": NAMESPACE, "counts": forwarder.counts}
    finally:
        if forwarder:
            forwarder.stop()
        os.close(host_fd)
        os.close(phone_fd)
        run("ip", "netns", "del", NAMESPACE, check=False)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--profile", choices=sorted(PROFILES), required=True)
    parser.add_argument("--queue-ms", type=float, default=100.0,
                        help="the link's buffer at its rate (tbf latency)")
    parser.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if os.geteuid() != 0:
        sys.exit("shaped_link.py: needs root (network namespaces, TUN devices, tc)")
    with shaped_link(args.profile, args.queue_ms) as link:
        print(f"shaped_link: {link['profile']}: {link['rtt_ms']} ms round trip, "
              f"{link['mbit'] or 'unlimited'} Mbit/s, {link['loss'] * 100:g} % loss; "
              f"serve on {HOST_IP}, run on the phone with ip netns exec {NAMESPACE}",
              file=sys.stderr)
        code = subprocess.call(command) if command else 0
        print(f"shaped_link: {link['counts']}", file=sys.stderr)
    sys.exit(code)


if __name__ == "__main__":
    main()
