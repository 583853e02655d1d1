"""A stand-in for systemd's notify socket (daemon_watchdog.sh).

notify_listener.py SOCKET OUT MAX_S: binds an AF_UNIX datagram socket at SOCKET, touches
SOCKET.ready, then writes every sd_notify message it receives to OUT as "t_rel message" lines
(t_rel: seconds since the listener started, monotonic clock; a datagram with several
assignments gives one line each), flushed at once. It exits by itself MAX_S seconds after the
start, or 0.3 s after STOPPING=1.
"""
import os
import socket
import sys
import time


def main() -> int:
    path, out, max_s = sys.argv[1], sys.argv[2], float(sys.argv[3])
    t0 = time.monotonic()
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(path)
    open(path + ".ready", "w").close()
    deadline = t0 + max_s
    with open(out, "w", buffering=1) as f:
        while True:
            now = time.monotonic()
            if now >= deadline:
                break
            s.settimeout(deadline - now)
            try:
                data = s.recv(65536)
            except socket.timeout:
                break
            t = time.monotonic() - t0
            for line in data.decode("utf-8", "replace").split("\n"):
                if line:
                    f.write(f"{t:.4f} {line}\n")
                    if line == "STOPPING=1":
                        deadline = min(deadline, time.monotonic() + 0.3)
    s.close()
    os.unlink(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
