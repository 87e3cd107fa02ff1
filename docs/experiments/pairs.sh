#!/bin/bash
# BEFORE=A AFTER=B pairs.sh N LIMIT STREAM [extra eval flags]: runs the builds A and B in turn, N
# times each, on LIMIT windows of STREAM at one core, and prints the median and p99 ms of mpc.
N=$1; LIMIT=$2; S=$3; shift 3
for r in $(seq 1 $N); do
  for b in before after; do
    bin=${BEFORE:?path to the build before}; [ $b = after ] && bin=${AFTER:?path to the build after}
    m=$(RAYON_NUM_THREADS=1 $bin eval --stream $S --methods mpc --limit $LIMIT --threads 1 "$@" 2>&1 | grep "^mpc" | awk '{print $10, $11}')
    echo -n "$b $m  "
  done; echo
done
