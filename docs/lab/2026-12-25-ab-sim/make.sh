#!/usr/bin/env bash
# The A/A and A/B simulations of the console's paired verdict (issue 54), from the runs in this
# folder. The runs: one jd-like stream, 40,000 parcels, the shipped model set.
#   packline gen --preset jd-like --n 40000 --seed 11 > s.csv
#   packline run --stream s.csv --max-parcels 50000 --planner policy --json > policy.jsonl
#   packline run --stream s.csv --max-parcels 50000 --planner mpc --trials 35 --seed 1 --json > mpc-35.jsonl   (stopped at 611 bins)
#   packline run --stream s.csv --max-parcels 50000 --planner mpc --budget-ms 3 --seed 1 --json > mpc-3ms-a.jsonl
#   packline run --stream s.csv --max-parcels 50000 --planner mpc --budget-ms 3 --seed 2 --json > mpc-3ms-b.jsonl
# A fixed trial count gives the same packing whatever the seed (mpc --trials 35 with seeds 1
# and 2 closed identical bins), so the A/A pairs two timed runs: the same configuration, whose
# decisions differ with the time each search got.
set -euo pipefail
cd "$(dirname "$0")"
P=${PACKLINE:-packline}
$P ab-sim --prod mpc-3ms-a.jsonl --mpc mpc-3ms-b.jsonl --shifts 1000 --seed 1 --svg aa.svg | tee aa.txt
$P ab-sim --prod mpc-3ms-a.jsonl --mpc mpc-3ms-b.jsonl --shifts 1000 --seed 2 --run-blocks 1 | tee aa-iid.txt
$P ab-sim --prod policy.jsonl --mpc mpc-35.jsonl --shifts 1000 --seed 1 --run-blocks 1 | tee aa-wide.txt
$P ab-sim --prod policy.jsonl --mpc mpc-35.jsonl --shifts 1000 --seed 1 --effect-pp 5 --svg ab-5pp.svg | tee ab-5pp.txt
$P ab-sim --prod policy.jsonl --mpc mpc-35.jsonl --shifts 1000 --seed 1 --effect-pp 2 --svg ab-2pp.svg | tee ab-2pp.txt
$P ab-sim --prod policy.jsonl --mpc mpc-35.jsonl --shifts 1000 --seed 1 --effect-pp 1 | tee ab-1pp.txt
