#!/usr/bin/env python3
"""The soak benchmark (issue "Faults that lose nothing silently", item 8). Not a test: it runs
for minutes. Standard library only.

    python3 docs/experiments/soak.py [PACKLINE] [--minutes 30] [--lines 8] [--sync] [--seed 1]

Sessions of `packline serve --lines L --record sK.mcap --resume s(K-1).mcap` (`--trials 20`),
each killed with SIGKILL after a random 20 to 60 s (a tenth of that, at least 8 s, below 3
minutes in all), then resumed from its log. In each session:

- a controller per line feeds parcels of the jd-like generator at 10x a real line's rate
  (2.5 a second: scan, plan, placed as planned, bin_closed when the plan says the bin is full)
  and counts the placements acknowledged;
- one watcher reads every view, one watches and never reads;
- an abuser opens connections that send bad JSON, 70 KB lines, unknown requests, plans on
  nothing and bursts of 500 `status`;
- every 2 s: the `status` round trip (3 calls) and the service's RSS.

Invariant, checked at each resume: the `steps` each line reports after the resume are the
placements acknowledged before the kill, less at most those of the last 2 s flush window
(with `--sync`: none less), or one more (the placement in flight at the kill, logged but its
ack never read). A line that comes back with more than it acknowledged, or fewer
than the window allows, fails the soak (exit 1). Prints one row per session and a summary:
placements, lost, RSS and status latency first and last.
"""
import csv
import json
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

args = sys.argv[1:]
BIN = args[0] if args and not args[0].startswith("--") else "target/release/packline"


def opt(name, default, kind=float):
    return kind(args[args.index(name) + 1]) if name in args else default


MINUTES = opt("--minutes", 30.0)
LINES = opt("--lines", 8, int)
SEED = opt("--seed", 1, int)
SYNC = "--sync" in args
RATE = 2.5  # parcels a second per line: 10x packline::line::LINE_RATE
WINDOW_S = 2.0  # the log's flush window without --sync


class Conn:
    def __init__(self, addr, timeout=30):
        self.s = socket.create_connection(addr, timeout=timeout)
        self.f = self.s.makefile("r")

    def call(self, v):
        self.s.sendall((json.dumps(v) + "\n").encode())
        while True:
            line = self.f.readline()
            if not line:
                raise EOFError("closed")
            r = json.loads(line)
            if r.get("type") != "view":
                return r

    def close(self):
        try:
            self.s.close()
        except OSError:
            pass


def rss_mb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def start(tmp, k):
    log = os.path.join(tmp, f"s{k}.mcap")
    cmd = [BIN, "serve", "--listen", "127.0.0.1:0", "--lines", str(LINES), "--trials", "20",
           "--record", log]
    if k > 0:
        cmd += ["--resume", os.path.join(tmp, f"s{k - 1}.mcap")]
    if SYNC:
        cmd.append("--sync")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = p.stdout.readline()
    if "listening on " not in first:
        raise SystemExit(f"session {k}: serve did not start: {first}{p.stderr.read()}")
    addr = first.split("listening on ")[1].split(": ")[0]
    host, port = addr.rsplit(":", 1)
    threading.Thread(target=p.stdout.read, daemon=True).start()
    threading.Thread(target=p.stderr.read, daemon=True).start()
    return p, (host, int(port))


def feeder(addr, line, parcels, k, stop, acked, acked_at):
    c = Conn(addr)
    i = 0
    nxt = time.time()
    try:
        while not stop.is_set():
            nxt += 1.0 / RATE
            time.sleep(max(0.0, nxt - time.time()))
            l, w, h = parcels[(line * 7919 + k * 104729 + i) % len(parcels)]
            r = c.call({"type": "scan", "line": line, "id": f"s{k}l{line}p{i}", "dims": [l, w, h]})
            i += 1
            if r["type"] != "ack":
                continue
            for _ in range(2):
                r = c.call({"type": "plan", "line": line, "deadline_ms": 200})
                if r["type"] != "placement":
                    break
                if r["bin_full"]:
                    c.call({"type": "bin_closed", "line": line})
                    continue
                p = r["placement"]
                a = c.call({"type": "placed", "line": line, "id": r["parcel"], "x": p["x"],
                            "y": p["y"], "orientation": p["orientation"]})
                if a["type"] == "ack":
                    acked[line] += 1
                    acked_at[line].append(time.time())
                break
    except (OSError, EOFError, ValueError):
        pass


def watcher(addr, read, stop):
    try:
        c = Conn(addr)
        c.s.sendall(b'{"type": "watch"}\n')
        if not read:
            c.s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            stop.wait()
            return
        while not stop.is_set() and c.f.readline():
            pass
    except (OSError, EOFError):
        pass


def abuser(addr, stop, rng):
    bad = [b"{not json\n", b"x" * 70000 + b"\n", b'{"type": "teleport"}\n',
           b'{"type": "plan", "line": 1}\n', b'{"type": "scan", "dims": [0, -1, 5]}\n',
           b'{"type": "placed", "id": "nope", "x": 0, "y": 0, "orientation": 0}\n', b"\n\n\n"]
    while not stop.is_set():
        try:
            c = Conn(addr, timeout=5)
            for _ in range(rng.randint(1, 20)):
                c.s.sendall(rng.choice(bad))
            if rng.random() < 0.2:
                c.s.sendall(b'{"type": "status"}\n' * 500)
            c.close()
        except OSError:
            pass
        stop.wait(0.5)


def check_resume(c, what, expected, window, failures):
    """Checks each line's rebuilt steps against `expected` (acknowledged placements), allowing
    `window[line]` fewer without --sync and one more (the placement in flight at the kill);
    sets `expected` to what was rebuilt and returns the placements lost."""
    lost = 0
    for line in expected:
        steps = c.call({"type": "status", "line": line})["steps"]
        missing = expected[line] - steps
        allowed = 0 if SYNC else window.get(line, 0)
        if missing < -1 or missing > allowed:
            failures.append(f"{what} line {line}: {expected[line]} acknowledged, {steps} "
                            f"rebuilt (the window allows {allowed})")
        lost += max(missing, 0)
        expected[line] = steps
    return lost


def main():
    rng = random.Random(SEED)
    tmp = tempfile.mkdtemp(prefix="soak-")
    gen = subprocess.run([BIN, "gen", "--preset", "jd-like", "--n", "50000", "--seed", str(SEED)],
                         capture_output=True, text=True, check=True).stdout
    parcels = [(int(r["length"]), int(r["width"]), int(r["height"]))
               for r in csv.DictReader(gen.splitlines())]
    end = time.time() + MINUTES * 60
    short = MINUTES < 3
    expected = {k: 0 for k in range(1, LINES + 1)}
    rows, failures, k = [], [], 0
    acked_window = {}
    total_acked, total_lost = 0, 0
    while time.time() < end:
        p, addr = start(tmp, k)
        # The invariant: what the lines rebuilt against what was acknowledged.
        c = Conn(addr)
        lost = check_resume(c, f"session {k}", expected, acked_window if k > 0 else {}, failures)
        total_lost += lost
        stop = threading.Event()
        acked = {line: 0 for line in range(1, LINES + 1)}
        acked_at = {line: [] for line in range(1, LINES + 1)}
        threads = [threading.Thread(target=feeder, args=(addr, line, parcels, k, stop, acked,
                                                          acked_at), daemon=True)
                   for line in range(1, LINES + 1)]
        threads += [threading.Thread(target=watcher, args=(addr, True, stop), daemon=True),
                    threading.Thread(target=watcher, args=(addr, False, stop), daemon=True),
                    threading.Thread(target=abuser, args=(addr, stop, rng), daemon=True)]
        for t in threads:
            t.start()
        life = rng.uniform(20, 60) / (10 if short else 1)
        life = max(life, 8.0)
        life = min(life, max(1.0, end - time.time()))
        t_end = time.time() + life
        ms, rss = [], []
        while time.time() < t_end:
            for _ in range(3):
                t0 = time.perf_counter()
                c.call({"type": "status", "line": 1})
                ms.append((time.perf_counter() - t0) * 1e3)
            rss.append(rss_mb(p.pid))
            time.sleep(2.0)
        killed = time.time()
        p.send_signal(signal.SIGKILL)
        p.wait()
        stop.set()
        c.close()
        for t in threads[:LINES]:
            t.join(timeout=5)
        # Placements acknowledged within the flush window before the kill may be lost.
        acked_window = {line: sum(1 for t in acked_at[line] if t > killed - WINDOW_S - 0.5)
                        for line in acked}
        for line in acked:
            expected[line] += acked[line]
        n = sum(acked.values())
        total_acked += n
        ms.sort()
        rows.append((k, life, n, lost, min(rss), max(rss), ms[len(ms) // 2],
                     ms[min(len(ms) - 1, int(len(ms) * 0.99))]))
        print(f"session {k}: {life:5.1f} s, {n} placements acknowledged, {lost} lost at its "
              f"start; RSS {min(rss):.0f}–{max(rss):.0f} MB; status median {rows[-1][6]:.2f} ms, "
              f"p99 {rows[-1][7]:.2f} ms", flush=True)
        k += 1
    # The last session's kill, checked by one more resume.
    p, addr = start(tmp, k)
    c = Conn(addr)
    lost = check_resume(c, "final resume", expected, acked_window, failures)
    total_lost += lost
    p.send_signal(signal.SIGTERM)
    p.wait()
    first, last = rows[0], rows[-1]
    print(f"{len(rows)} sessions in {MINUTES:g} min, {LINES} lines at {RATE} parcels/s each"
          f"{', --sync' if SYNC else ''}: {total_acked} placements acknowledged, {total_lost} "
          f"lost at the resumes; RSS max {first[5]:.0f} MB (first session) → {last[5]:.0f} MB "
          f"(last); status median {first[6]:.2f} → {last[6]:.2f} ms, p99 {first[7]:.2f} → "
          f"{last[7]:.2f} ms")
    if last[5] > 2 * first[5] + 20:
        failures.append(f"RSS grew from {first[5]:.0f} MB to {last[5]:.0f} MB")
    if failures:
        print("FAILED:\n  " + "\n  ".join(failures))
        sys.exit(1)
    print("every acknowledged placement was rebuilt" + ("" if SYNC else
          " or lost within the 2 s flush window"))


if __name__ == "__main__":
    main()
