"""What both MAVLink checks share: a check that records failures, and a
free loopback UDP port."""

import socket

failures = []


def check(ok, what):
    """Prints the check's outcome; a failed one is remembered."""
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def free_udp_port():
    """A UDP port free on 127.0.0.1 right now."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port
