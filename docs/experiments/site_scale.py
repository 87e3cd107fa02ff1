#!/usr/bin/env python3
"""The site console at scale (issue "The site console", item 5). A benchmark, not a test.
Standard library only.

    python3 docs/experiments/site_scale.py [PACKLINE] [--services 20] [--lines 8] [--rate 1] [--seconds 30]
                               [--fps 10]

Starts SERVICES `packline serve --lines LINES --trials 1` on this machine, a `packline feed
--lines LINES --rate RATE` into each (RATE parcels a second per line: 0.25 is a real line), and
one site console over all of them in a 120x40 pseudo-terminal (`console --connect dock-NN=ADDR
...`). Then:

- for SECONDS: the console's CPU (utime + stime from /proc, as a share of one core) and the
  bytes a second it writes to its terminal, with every line changing;
- the redraw after a change: the console filters its overview to one line (`/dock-07/3`), then
  a client switches that line's mode at the service, 10 times, and the time from the request
  to the new mode's text on the console's terminal is taken (median and max).

Prints one line per figure.
"""
import fcntl
import json
import os
import pty
import re
import select
import socket
import struct
import subprocess
import sys
import tempfile
import termios
import threading
import time

args = sys.argv[1:]
BIN = args[0] if args and not args[0].startswith("--") else "target/release/packline"


def opt(name, default, kind=float):
    return kind(args[args.index(name) + 1]) if name in args else default


SERVICES = opt("--services", 20, int)
LINES = opt("--lines", 8, int)
RATE = opt("--rate", 1.0)
SECONDS = opt("--seconds", 30.0)
FPS = opt("--fps", 10, int)


def start_service():
    p = subprocess.Popen([BIN, "serve", "--listen", "127.0.0.1:0", "--lines", str(LINES),
                          "--trials", "1", "--max-connections", "16"],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    first = p.stdout.readline()
    addr = first.split("listening on ")[1].split(":")[0:2]
    return p, addr[0] + ":" + addr[1]


class Pty:
    """The console in a pseudo-terminal of 120x40; counts and keeps what it writes."""

    def __init__(self, argv):
        self.master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
        env = dict(os.environ, TERM="xterm-256color")
        self.p = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave, env=env,
                                  start_new_session=True)
        os.close(slave)
        self.bytes = 0
        self.out = bytearray()
        self.lock = threading.Lock()
        threading.Thread(target=self.read, daemon=True).start()

    def read(self):
        while True:
            r, _, _ = select.select([self.master], [], [], 0.5)
            if not r:
                if self.p.poll() is not None:
                    return
                continue
            try:
                b = os.read(self.master, 65536)
            except OSError:
                return
            if not b:
                return
            with self.lock:
                self.bytes += len(b)
                self.out += b
                del self.out[:-200000]

    def send(self, b):
        os.write(self.master, b)

    def since(self, mark):
        with self.lock:
            return bytes(self.out[mark:]) if mark <= len(self.out) else b""

    def mark(self):
        with self.lock:
            return len(self.out)

    def wait_for(self, needle, timeout):
        """Waits for `needle` in what was written, escapes and spaces left out (the terminal is
        written in runs of changed cells, with cursor moves between words)."""
        want = needle.replace(b" ", b"")
        t = time.time()
        while time.time() - t < timeout:
            with self.lock:
                if want in re.sub(rb"\x1b\[[0-9;?]*[A-Za-z]", b"", bytes(self.out)).replace(b" ", b""):
                    return True
            time.sleep(0.02)
        return False


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def main():
    tmp = tempfile.mkdtemp(prefix="site-scale-")
    stream = os.path.join(tmp, "s.csv")
    with open(stream, "w") as f:
        subprocess.run([BIN, "gen", "--preset", "jd-like", "--n", "20000", "--seed", "3"],
                       stdout=f, check=True)
    services = [start_service() for _ in range(SERVICES)]
    feeds = [subprocess.Popen([BIN, "feed", "--stream", stream, "--connect", a, "--lines",
                               str(LINES), "--rate", str(RATE)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for _, a in services]
    argv = [BIN, "console", "--fps", str(FPS)]
    for k, (_, a) in enumerate(services):
        argv += ["--connect", f"dock-{k + 1:02}={a}"]
    con = Pty(argv)
    try:
        total = SERVICES * LINES
        if not con.wait_for(f"{SERVICES} services ({SERVICES} up), {total} lines".encode(), 60):
            sys.exit("the console did not show the site")
        time.sleep(3)
        c0, b0, t0 = cpu_s(con.p.pid), con.bytes, time.time()
        time.sleep(SECONDS)
        c1, b1, t1 = cpu_s(con.p.pid), con.bytes, time.time()
        dt = t1 - t0
        print(f"site of {SERVICES} services x {LINES} lines = {total} lines, each fed "
              f"{RATE} parcels/s, console at 120x40 and --fps {FPS}:")
        print(f"  console CPU {100 * (c1 - c0) / dt:.1f}% of one core; "
              f"{(b1 - b0) / dt / 1024:.1f} KiB/s to its terminal over {dt:.0f} s")
        # One line on screen, then switch it at its service and time the redraw.
        line, svc = 3, 7 if SERVICES >= 7 else 1
        con.send(f"/dock-{svc:02}/{line}".encode())
        con.send(b"\r")
        time.sleep(1.5)
        s = socket.create_connection(tuple(services[svc - 1][1].rsplit(":", 1)[0:1])
                                     + (int(services[svc - 1][1].rsplit(":", 1)[1]),))
        f = s.makefile("r")
        lat = []
        mode = "PROD"
        for _ in range(10):
            m = con.mark()
            t = time.time()
            s.sendall((json.dumps({"type": "mode", "line": line, "mode": mode,
                                   "by": "site_scale"}) + "\n").encode())
            while True:
                if mode.encode() in con.since(m):
                    lat.append((time.time() - t) * 1000)
                    break
                if time.time() - t > 5:
                    lat.append(float("inf"))
                    break
                time.sleep(0.002)
            # Skip the service's reply (and any view lines) before the next switch.
            mode = "MPC" if mode == "PROD" else "PROD"
            time.sleep(0.6)
        lat.sort()
        print(f"  a mode switch at the service shown on the console: median "
              f"{lat[len(lat) // 2]:.0f} ms, max {lat[-1]:.0f} ms (10 switches: "
              f"{', '.join(f'{x:.0f}' for x in lat)})")
        con.send(b"q")
        con.p.wait(timeout=10)
    finally:
        for p in feeds:
            p.kill()
        for p, _ in services:
            p.terminate()
        for p, _ in services:
            p.wait()
        if con.p.poll() is None:
            con.p.kill()


main()
