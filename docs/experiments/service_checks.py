#!/usr/bin/env python3
"""What `packline serve` must survive, measured (standard library only):

    python3 docs/experiments/service_checks.py [PACKLINE]      # default target/release/packline

1. A slow plan on line 1 (--budget-ms 3000): the round trip of a `status` of line 1, and of a
   second `plan` with deadline 50 ms, while the search runs.
2. `ulimit -n 256` and 600 connections: how many are served, how many are refused by name, and
   whether the first ones still answer; then SIGTERM and the log is complete.
3. Five placements, 5 s idle, `kill -9`: the placements `inspect` finds; then `serve --resume`
   and its `status`, and a `feed` that finishes the stream into the same bins.
4. The earlier attacks: `deadline_ms: 1e308`, 3000 scans with 60 KB ids, 2000 scans past the
   queue limit, 2000 `watch` on one connection; the service's RSS and threads after them.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

BIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/packline"


def serve(*args, prefix=""):
    cmd = f"{prefix}exec {BIN} serve --listen 127.0.0.1:0 " + " ".join(args)
    p = subprocess.Popen(["bash", "-c", cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = p.stdout.readline()
    addr = first.split("listening on ")[1].split(": ")[0]
    host, port = addr.rsplit(":", 1)
    return p, (host, int(port)), addr


class Conn:
    def __init__(self, addr):
        self.s = socket.create_connection(addr, timeout=30)
        self.f = self.s.makefile("r")

    def send(self, v):
        self.s.sendall((json.dumps(v) + "\n").encode())

    def reply(self):
        while True:
            line = self.f.readline()
            if not line:
                raise EOFError("closed")
            v = json.loads(line)
            if v.get("type") != "view":
                return v

    def call(self, v):
        self.send(v)
        return self.reply()


def slow_plan():
    p, addr, _ = serve("--budget-ms", "3000")
    a = Conn(addr)
    for i in range(5):
        a.call({"type": "scan", "id": f"p{i}", "dims": [20, 20, 20]})
    a.send({"type": "plan", "req": "slow"})
    time.sleep(0.2)  # the search is under way
    b = Conn(addr)
    ms = []
    for _ in range(20):
        t = time.perf_counter()
        r = b.call({"type": "status", "line": 1})
        ms.append((time.perf_counter() - t) * 1e3)
        assert r["type"] == "ack", r
    t = time.perf_counter()
    second = b.call({"type": "plan", "line": 1, "deadline_ms": 50})
    second_ms = (time.perf_counter() - t) * 1e3
    slow = a.reply()
    ms.sort()
    print(f"1. slow plan (3000 ms budget) on line 1; meanwhile 20 `status` of line 1: "
          f"median {ms[10]:.2f} ms, max {ms[-1]:.2f} ms; a second plan (deadline 50 ms) answered in "
          f"{second_ms:.1f} ms, fallback={second['fallback']}; the slow plan: {slow['ms']:.0f} ms, "
          f"{slow['trials']} trials, fallback={slow['fallback']}")
    p.terminate()
    p.wait()


def many_connections(tmp):
    log = os.path.join(tmp, "fds.mcap")
    p, addr, _ = serve("--record", log, prefix="ulimit -n 256; ")
    conns, served, refused, failed = [], 0, 0, 0
    codes = {}
    for i in range(600):
        try:
            c = Conn(addr)
            r = c.call({"type": "status"})
            if r["type"] == "ack":
                served += 1
                conns.append(c)
            else:
                refused += 1
                codes[r["code"]] = codes.get(r["code"], 0) + 1
                c.s.close()
        except (OSError, EOFError) as e:
            failed += 1
            codes[type(e).__name__] = codes.get(type(e).__name__, 0) + 1
    still = sum(1 for c in conns[:10] if c.call({"type": "status"})["type"] == "ack")
    scan = conns[0].call({"type": "scan", "id": "after-600", "dims": [10, 10, 10]})
    for c in conns:
        c.s.close()
    p.send_signal(signal.SIGTERM)
    p.wait(timeout=30)
    err = p.stderr.read().strip().splitlines()
    insp = subprocess.run([BIN, "inspect", log], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"2. ulimit -n 256, 600 connections opened one after another and kept: {served} served, "
          f"{refused} refused by name {codes}, {failed} failed; the first 10 still answer: {still}/10; "
          f"a scan after all that: {scan['type']}; SIGTERM: exit {p.returncode}; `{insp}`; "
          f"stderr's last line: {err[-1] if err else ''}")


def kill_and_resume(tmp):
    stream = os.path.join(tmp, "s.csv")
    with open(stream, "w") as f:
        subprocess.run([BIN, "gen", "--preset", "jd-like", "--n", "60", "--seed", "3"], stdout=f, check=True)
    log1, log2 = os.path.join(tmp, "one.mcap"), os.path.join(tmp, "two.mcap")
    p, addr, a = serve("--trials", "50", "--record", log1)
    out = subprocess.run([BIN, "feed", "--stream", stream, "--connect", a, "--max-placements", "5"],
                         capture_output=True, text=True, check=True).stdout.strip()
    time.sleep(5)
    p.kill()
    p.wait()
    insp = subprocess.run([BIN, "inspect", log1], capture_output=True, text=True).stdout
    dec = [l for l in insp.splitlines() if "/line/1/decision" in l or "/line/1/scan" in l]
    print(f"3. feed: {out.splitlines()[0]}\n   5 s idle, kill -9; inspect: {insp.splitlines()[0]}; "
          + "; ".join(" ".join(l.split()) for l in dec))
    p, addr, a = serve("--trials", "50", "--resume", log1, "--record", log2)
    st = Conn(addr).call({"type": "status"})
    print(f"   serve --resume: status items={st['items']} queue={st['queue']} last_scan={st['last_scan']} "
          f"steps={st['steps']}")
    out = subprocess.run([BIN, "feed", "--stream", stream, "--connect", a],
                         capture_output=True, text=True, check=True).stdout.strip()
    print(f"   feed: {out.splitlines()[0]}")
    p.send_signal(signal.SIGTERM)
    p.wait()


def proc(pid, field):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return line.split(":")[1].strip()


def attacks():
    p, addr, _ = serve("--trials", "10")
    pid = p.pid
    c = Conn(addr)
    huge = c.call({"type": "plan", "deadline_ms": 1e308})
    rss0, threads0 = proc(pid, "VmRSS"), proc(pid, "Threads")
    big = "x" * 60000
    codes = {}
    for i in range(3000):
        r = c.call({"type": "scan", "id": f"{i}{big}", "dims": [10, 10, 10]})
        codes[r.get("code", r["type"])] = codes.get(r.get("code", r["type"]), 0) + 1
    for i in range(2000):
        r = c.call({"type": "scan", "id": f"q{i}", "dims": [10, 10, 10]})
        codes[r.get("code", r["type"])] = codes.get(r.get("code", r["type"]), 0) + 1
    w = Conn(addr)
    watch = {}
    for i in range(2000):
        r = w.call({"type": "watch"})
        k = r.get("code", r["type"])
        watch[k] = watch.get(k, 0) + 1
    rss1, threads1 = proc(pid, "VmRSS"), proc(pid, "Threads")
    print(f"4. plan with deadline_ms 1e308: {huge['code']} ({huge['field']}); 3000 scans with 60 KB "
          f"ids then 2000 small ones: {codes}; 2000 watch on one connection: {watch}; service RSS "
          f"{rss0} -> {rss1}, threads {threads0} -> {threads1}; still serving: "
          f"{Conn(addr).call({'type': 'status'})['type']}")
    p.terminate()
    p.wait()
    r = subprocess.run([BIN, "run", "--stream", "/dev/null", "--budget-ms", "1e308"], capture_output=True, text=True)
    print(f"   run --budget-ms 1e308: exit {r.returncode}: {r.stderr.strip().splitlines()[0]}")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        slow_plan()
        many_connections(tmp)
        kill_and_resume(tmp)
        attacks()


if __name__ == "__main__":
    main()
