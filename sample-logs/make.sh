#!/usr/bin/env bash
# Regenerates the sample logs (run from the repository root after `cargo build --release`).
set -euo pipefail
bin=${PACKLINE:-target/release/packline}
tmp=$(mktemp -d)
"$bin" gen --preset jd-like --n 300 --seed 3 > "$tmp/jd-300.csv"
"$bin" gen --preset jd-like --n 150 --seed 5 > "$tmp/jd-150.csv"
"$bin" gen --preset pct-discrete --n 300 --seed 9 > "$tmp/pct-300.csv"
# The production policy for 150 parcels, then switched to MPC by the command line.
"$bin" run --stream "$tmp/jd-300.csv" --planner policy --switch-at 150 --force --record sample-logs/jd-policy-then-mpc.mcap
# MPC-3D-BP throughout (the compiled-in set's trials, N = 4).
"$bin" run --stream "$tmp/jd-150.csv" --planner mpc --force --record sample-logs/jd-mpc.mcap
# PCT's benchmark bin with its model.
"$bin" run --stream "$tmp/pct-300.csv" --planner policy --bin 10x10x10 --model models/pct-discrete.json --force --record sample-logs/pct-policy.mcap
# A shift: 150 parcels of the jd-like pool, 100 Bischoff–Ratcliff boxes the model never saw, 150
# of the pool again. The shift alarm is raised in the BR stretch and cleared after it.
"$bin" gen --preset jd-like --iid --n 300 --seed 3 > "$tmp/pool.csv"
"$bin" gen --preset br --n 100 --seed 4 > "$tmp/br.csv"
{ head -151 "$tmp/pool.csv"; tail -n +2 "$tmp/br.csv" | awk -F, 'BEGIN{OFS=","}{$1=1000+NR; print}'; tail -n +152 "$tmp/pool.csv"; } > "$tmp/shift.csv"
"$bin" run --stream "$tmp/shift.csv" --planner mpc --force --record sample-logs/jd-shift-alarm.mcap
rm -rf "$tmp"
ls -l sample-logs/*.mcap
