"""What both MAVLink checks share: a check that records failures, the
verdict at the end, and a free loopback UDP port."""

import socket
import sys

failures = []


def check(ok, what):
    """Prints the check's outcome; a failed one is remembered."""
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def finish(what):
    """Exits non-zero if any check failed, else says that all `what` checks passed."""
    if failures:
        print("%d checks failed" % len(failures))
        sys.exit(1)
    print("all %s checks passed" % what)


def free_udp_port():
    """A UDP port free on 127.0.0.1 right now."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port
