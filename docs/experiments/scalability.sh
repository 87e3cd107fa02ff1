#!/usr/bin/env bash
# The paper's Figures 8 and 9 for our searches: lookahead N = 1..8 at n = 100 trials, and
# n = 10..1000 trials at N = 4, for mpc, random-walk, mcts and rtdp.
#
#   docs/experiments/scalability.sh STREAM.csv MODEL.json OUT_DIR [extra eval flags...]
#
# Writes OUT_DIR/N-<N>.json and OUT_DIR/n-<n>.json (packline eval --json), then
# docs/experiments/plot_scalability.py turns them into a table and docs/scalability.png.
set -euo pipefail
stream=$1; model=$2; out=$3; shift 3
mkdir -p "$out"
bin=${PACKLINE:-target/release/packline}
methods=mpc,random-walk,mcts,rtdp
# REDO=m1,m2: where a point's JSON exists, re-run only these methods and splice them in.
splice=$(cd "$(dirname "$0")" && pwd)/splice.py
point() { # NAME EVAL-FLAGS...
  local name=$1; shift
  if [[ -n ${REDO:-} && -f $out/$name.json ]]; then
    "$bin" eval --stream "$stream" --model "$model" --methods "$REDO" --json "$out/$name.redo.json" "$@" > "$out/$name.redo.txt"
    python3 "$splice" "$out/$name.json" "$out/$name.redo.json"
  else
    "$bin" eval --stream "$stream" --model "$model" --methods "$methods" --json "$out/$name.json" "$@" > "$out/$name.txt"
  fi
}
for N in 1 2 3 4 5 6 7 8; do
  point "N-$N" --lookahead "$N" --trials 100 "$@"
done
for n in 10 30 100 300 1000; do
  point "n-$n" --lookahead 4 --trials "$n" "$@"
done
