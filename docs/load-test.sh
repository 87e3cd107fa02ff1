#!/usr/bin/env bash
# Load test of `packline serve` on loopback: K lines fed at 10× a real line's rate for S seconds.
# A real arm places about one parcel every 2 s (0.5 parcels/s); 10× is 5 parcels/s per line.
# Usage: docs/load-test.sh [LINES=8] [SECONDS=60] [DEADLINE_MS=50]  (prints the feed's report)
set -euo pipefail
lines=${1:-8}
secs=${2:-60}
deadline=${3:-50}
cd "$(dirname "$0")/.."
cargo build --release -q
bin=target/release/packline
tmp=$(mktemp -d)
trap 'kill $serve 2>/dev/null || true; rm -rf "$tmp"' EXIT
$bin gen --preset jd-like --n 2000 --seed 11 > "$tmp/stream.csv"
$bin serve --listen 127.0.0.1:0 --lines "$lines" --planner mpc --record "$tmp/load.mcap" > "$tmp/serve.out" &
serve=$!
for _ in $(seq 50); do grep -q "listening on" "$tmp/serve.out" && break; sleep 0.1; done
addr=$(sed -n 's/.*listening on \([0-9.]*:[0-9]*\):.*/\1/p' "$tmp/serve.out")
echo "# $(date -u +%F) $(nproc) cores: $lines lines × 5 parcels/s for ${secs}s, plan deadline ${deadline} ms, planner mpc (100 trials), recording"
$bin feed --stream "$tmp/stream.csv" --connect "$addr" --lines "$lines" --rate 5 \
    --deadline-ms "$deadline" --duration-s "$secs"
echo "# service CPU time: $(ps -o times= -p $serve | tr -d ' ') s over ${secs} s"
kill -TERM $serve
wait $serve || true
$bin inspect "$tmp/load.mcap" | head -3
