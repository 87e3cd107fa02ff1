#!/usr/bin/env python3
"""The watcher benchmark (issue "Faults that lose nothing silently", item 3), standard library
only:

    python3 docs/experiments/watchers.py [PACKLINE] [--bins 10000] [--calls 300]

1. `packline serve --lines 1`; a controller closes BINS bins (one cage-sized parcel each:
   scan, placed, bin_closed, pipelined), with no watcher attached.
2. `status` of the line, CALLS times, while the controller keeps closing bins: with no watcher,
   then with 8 watchers of which 4 read every view and 4 never read one.
3. The service's RSS (VmRSS) after the fill and after the watchers' run.

Prints one line per phase: median and p99 `status` round trip in ms, and the RSS in MB.
"""
import json
import socket
import subprocess
import sys
import threading
import time

args = sys.argv[1:]
BIN = args[0] if args and not args[0].startswith("--") else "target/release/packline"


def opt(name, default):
    return int(args[args.index(name) + 1]) if name in args else default


BINS = opt("--bins", 10000)
CALLS = opt("--calls", 300)
CAGE = [94, 80, 160]


class Conn:
    def __init__(self, addr):
        self.s = socket.create_connection(addr, timeout=120)
        self.f = self.s.makefile("r")

    def send(self, v):
        self.s.sendall((json.dumps(v) + "\n").encode())

    def reply(self):
        while True:
            v = json.loads(self.f.readline())
            if v.get("type") != "view":
                return v

    def call(self, v):
        self.send(v)
        return self.reply()


def close_bins(c, first, n, batch=200):
    """Closes n bins of one cage-sized parcel each, `batch` bins' requests in flight."""
    k = first
    while k < first + n:
        m = min(batch, first + n - k)
        out = []
        for j in range(k, k + m):
            out.append(json.dumps({"type": "scan", "id": f"p{j}", "dims": CAGE}))
            out.append(json.dumps({"type": "placed", "id": f"p{j}", "x": 0, "y": 0, "orientation": 0}))
            out.append(json.dumps({"type": "bin_closed", "reason": "full"}))
        c.s.sendall(("\n".join(out) + "\n").encode())
        for _ in range(3 * m):
            r = c.reply()
            assert r["type"] == "ack", r
        k += m
    return k


def rss_mb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def timed_status(addr, driver, first):
    """CALLS `status` round trips while `driver` keeps closing bins; returns (median, p99)."""
    stop = threading.Event()
    at = [first]

    def drive():
        while not stop.is_set():
            at[0] = close_bins(driver, at[0], 20, batch=20)

    t = threading.Thread(target=drive, daemon=True)
    t.start()
    c = Conn(addr)
    ms = []
    for _ in range(CALLS):
        t0 = time.perf_counter()
        r = c.call({"type": "status"})
        ms.append((time.perf_counter() - t0) * 1e3)
        assert r["type"] == "ack", r
    stop.set()
    t.join()
    ms.sort()
    return ms[len(ms) // 2], ms[min(len(ms) - 1, int(len(ms) * 0.99))], at[0], r


def main():
    p = subprocess.Popen([BIN, "serve", "--listen", "127.0.0.1:0", "--lines", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    addr = p.stdout.readline().split("listening on ")[1].split(": ")[0]
    host, port = addr.rsplit(":", 1)
    addr = (host, int(port))
    ctl = Conn(addr)
    t0 = time.time()
    at = close_bins(ctl, 0, BINS)
    print(f"{BIN}: {BINS} bins closed in {time.time() - t0:.1f} s; RSS {rss_mb(p.pid):.0f} MB")
    med, p99, at, _ = timed_status(addr, ctl, at)
    print(f"  no watcher:  status median {med:.3f} ms, p99 {p99:.3f} ms; RSS {rss_mb(p.pid):.0f} MB")
    readers, stalled = [], []
    got = [0] * 4

    def read(i, c):
        try:
            while c.f.readline():
                got[i] += 1
        except OSError:
            pass

    for i in range(8):
        c = Conn(addr)
        assert c.call({"type": "watch"})["type"] == "ack"
        if i < 4:
            threading.Thread(target=read, args=(i, c), daemon=True).start()
            readers.append(c)
        else:
            # Never read: its socket buffers fill, then the service holds what it has not sent.
            c.s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            stalled.append(c)
    time.sleep(1.0)
    med, p99, at, last = timed_status(addr, ctl, at)
    print(f"  8 watchers (4 stalled): status median {med:.3f} ms, p99 {p99:.3f} ms; "
          f"RSS {rss_mb(p.pid):.0f} MB; {at} bins closed; views read by each reader: "
          f"{min(got)}..{max(got)}; status says watchers {last.get('watchers', '–')}, "
          f"views dropped {last.get('views_dropped', '–')}")
    p.kill()
    p.wait()


if __name__ == "__main__":
    main()
