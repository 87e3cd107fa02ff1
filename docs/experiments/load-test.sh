#!/usr/bin/env bash
# Load test of `packline serve` on loopback: K lines fed at 10× a real line's rate for S seconds.
# A real arm places about one parcel every 2 s (0.5 parcels/s); 10× is 5 parcels/s per line.
# Beside it, IDLE connections (200) are held open and silent, as forgotten consoles and half-dead
# controllers would be.
# Usage: docs/experiments/load-test.sh [LINES=8] [SECONDS=60] [DEADLINE_MS=50] [IDLE=200]  (prints the feed's report)
set -euo pipefail
lines=${1:-8}
secs=${2:-60}
deadline=${3:-50}
idle=${4:-200}
cd "$(dirname "$0")/../.."
cargo build --release -q
bin=target/release/packline
tmp=$(mktemp -d)
trap 'kill $serve $holder 2>/dev/null || true; rm -rf "$tmp"' EXIT
holder=
$bin gen --preset jd-like --n 2000 --seed 11 > "$tmp/stream.csv"
$bin serve --listen 127.0.0.1:0 --lines "$lines" --planner mpc --record "$tmp/load.mcap" > "$tmp/serve.out" &
serve=$!
for _ in $(seq 50); do grep -q "listening on" "$tmp/serve.out" && break; sleep 0.1; done
addr=$(sed -n 's/.*listening on \([0-9.]*:[0-9]*\):.*/\1/p' "$tmp/serve.out")
python3 - "$addr" "$idle" "$secs" > "$tmp/idle.out" <<'PY' &
import socket, sys, time
host, port = sys.argv[1].rsplit(":", 1)
held = [socket.create_connection((host, int(port))) for _ in range(int(sys.argv[2]))]
print(f"{len(held)} idle connections open", flush=True)
time.sleep(float(sys.argv[3]) * 0.9)
# Near the end of the run, each must still be open: a silent peer is only closed after
# --idle-timeout-s (300 s), and holding them must not have cost the service anything.
still = 0
for s in held:
    s.setblocking(False)
    try:
        still += s.recv(1) != b""
    except BlockingIOError:
        still += 1
print(f"{still} of {len(held)} idle connections still open near the end", flush=True)
PY
holder=$!
for _ in $(seq 100); do grep -q "idle connections open" "$tmp/idle.out" && break; sleep 0.1; done
echo "# $(date -u +%F) $(nproc) cores: $lines lines × 5 parcels/s for ${secs}s, plan deadline ${deadline} ms, planner mpc (100 trials), recording, $(head -1 "$tmp/idle.out") beside it"
$bin feed --stream "$tmp/stream.csv" --connect "$addr" --lines "$lines" --rate 5 \
    --deadline-ms "$deadline" --duration-s "$secs"
echo "# service CPU time: $(ps -o times= -p $serve | tr -d ' ') s over ${secs} s"
kill -TERM $serve
wait $serve || true
wait $holder || true
tail -1 "$tmp/idle.out"
$bin inspect "$tmp/load.mcap" | head -3
