#!/usr/bin/env bash
# Placements before and after the house's moves, byte for byte: 30 PCT sequences (mpc over
# models/pct-set.json) and 6 Realistic jd-like windows (mpc, policy-reorder, policy on the
# shipped default set), every per-window file compared with cmp.
#   bash docs/lab/2026-12-25-house/placements.sh OLD_BINARY NEW_BINARY OUT_DIR
set -euo pipefail
old=$1 new=$2 out=$3
mkdir -p "$out"
cd "$(dirname "$0")/../../.."
[[ -f "$out/pct.csv" ]] || "$new" gen --preset pct-discrete --n 4500 --seed 2 > "$out/pct.csv"
[[ -f "$out/jd.csv" ]] || "$new" gen --preset jd-like --n 1800 --seed 7 > "$out/jd.csv"
for b in old new; do
  bin=${!b}
  RAYON_NUM_THREADS=1 "$bin" eval --stream "$out/pct.csv" --bin 10x10x10 --window 150 --stride 150 \
    --limit 30 --model models/pct-set.json --threads 1 --methods mpc --trials 50 \
    --per-window "$out/pct-$b.csv" > "$out/pct-$b.txt"
  RAYON_NUM_THREADS=1 "$bin" eval --stream "$out/jd.csv" --setting realistic --window 300 --stride 300 \
    --limit 6 --threads 1 --methods mpc,policy-reorder,policy --trials 35 \
    --per-window "$out/jd-$b.csv" > "$out/jd-$b.txt"
done
for f in pct jd; do
  if cmp "$out/$f-old.csv" "$out/$f-new.csv"; then
    echo "$f: per-window files byte-identical ($(($(wc -l < "$out/$f-new.csv") - 1)) rows)"
  else
    echo "$f: DIFFER"; exit 1
  fi
done
