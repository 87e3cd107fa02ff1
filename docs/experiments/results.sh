#!/usr/bin/env bash
# Every table of docs/lab/2026-12-24-results.md, one stage at a time:
#
#   docs/experiments/results.sh STAGE [STAGE...]
#
# Stages: data, plan-end, pct-mix-samples, jd-every, pct-end-moves, jd-every-real, pct-set, jd-critic-s16, jd-k8, jd-k8-rest, jd-pareto-k8, cp-pareto-set, pct-set-nsweep, pct-nsweep, cp-forecast, pct-t1, pct-1000, pct-t2, pct-lookahead, pct-bfs, jd-t1, jd-t2, jd-all, jd-t2-all, jd-forecast, pct-forecast, jd-headroom, jd-foreign, cp-t1,
# cp-t2, jd-sweeps, gen.
# Work happens in $WORK (default ../scratch/results); the binary is $PACKLINE (default
# target/release/packline); each eval runs on $THREADS threads (default 1: decision times are
# one core's). Each run's JSON is kept (OUT.md.d/) and reused, so a stage that was stopped
# picks up where it was. The sizes ($PCT_LIMIT, $JD_LIMIT, ...) are the ones docs/lab/2026-12-24-results.md
# reports; raise them for tighter intervals. REDO=m1,m2 re-runs only those methods of a stage
# whose runs exist (table.py), e.g. after a change to the search.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
B=${PACKLINE:-$repo/target/release/packline}
W=${WORK:-$repo/../scratch/results}
T="python3 $here/table.py"
TH=${THREADS:-1}
PCT_LIMIT=${PCT_LIMIT:-200}    # Table 1, Virtual (pct-1000: policy and mpc on all 1000)
PCT_LIMIT2=${PCT_LIMIT2:-200}  # Table 1 Realistic and Table 2
JD_LIMIT=${JD_LIMIT:-150}
CP_LIMIT=${CP_LIMIT:-150}
SWEEP_LIMIT=${SWEEP_LIMIT:-40}
M=$repo/models
mkdir -p "$W"
cd "$W"

# The tables of earlier stops were measured with the paper's plan end at 100 trials, valued by
# the prior's own critic: the defaults then. They keep them here (the default is now the model
# set's: on the cage --plan-end run with K = 8 at 35 trials, valued by the search critics).
# eval takes each flag once, so a stream's flags (pct0, jd0, ...) are kept apart from the plan
# end: $X is $X0 $old, and a stage that sets its own plan end or trials builds on $X0 with
# $paper or $f4 and its trials.
paper="--plan-end paper --own-critic"
f4="--plan-end forecast --forecast 4 --own-critic"  # the forecast rows: K = 4, the prior's critic
old="$paper --trials 100"
pct0="--stream pct.csv --bin 10x10x10 --window 150 --stride 150 --model $M/pct-discrete.json --threads $TH"
pct="$pct0 $old"
pct_gopt="--gopt-model $M/gopt-pct-discrete.json"
pct_real="--gripper 2x2 --margin 0"
jd0="--stream jd-shift.csv --threads $TH"
jd="$jd0 $old"
jd_gopt="--gopt-model $M/gopt-default.json"
cp="--stream cp-test.csv --model cp-model.json --threads $TH $old"
t1="lsah,onlinebph,macs,dbl,policy,policy-reorder,gopt,mpc-gopt,mpc"
t2="random-walk,rtdp,mcts,mpc-no-wsp,mpc-no-sapuct,policy,mpc"
# e OUT FLAGS...: one eval with its per-window rows in OUT-pw.csv and its table in OUT.txt,
# skipped where OUT-pw.csv exists.
e() { out=$1; shift; [[ -f $out-pw.csv ]] || "$B" eval "$@" --per-window $out-pw.csv > $out.txt; }
# policy and mpc on 200 evenly spaced PCT sequences: the run pct-forecast and pct-lookahead pair
# against.
pct_f0() { [[ -f pct-f0.csv ]] || $T "$B" pct-f0.md --settings virtual -- $pct --limit 200 --methods policy,mpc --per-window pct-f0.csv; }

for stage in "$@"; do
  case $stage in
    data)
      # The PCT benchmark, the shifted jd-like stream, and the case-pick log split by time.
      [[ -f pct.csv ]] || "$B" gen --preset pct-discrete --n 150000 --seed 1 > pct.csv
      [[ -f jd-shift.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 5 > jd-shift.csv
      f=$repo/../shared/data/pg-casepick-train.csv
      if [[ -f $f && ! -f cp-test.csv ]]; then
        # The first 9,390 rows (2022-06-09 .. 06-18 05:43) train, the last 4,024 test.
        (head -1 "$f"; sed -n '2,9391p' "$f") > cp-train.csv
        (head -1 "$f"; sed -n '9392,$p' "$f") > cp-test.csv
      fi
      # Tables 1 and 2 (stages cp-t1, cp-t2) used cp-model.json, whose command is not certain
      # (docs/lab/2026-12-24-results.md, the data); everything since stop 36 uses cp-iid.json (stage cp-forecast),
      # which ends on its updates, not on the clock.
      [[ -f cp-model.json ]] || echo "cp-model.json: not kept; for stages cp-t1 and cp-t2 train one, e.g. $B train --train cp-train.csv --out cp-model.json --updates 1500 --seed 1 (docs/lab/2026-12-24-results.md, the data)"
      ;;
    pct-nsweep)
      # Trials n from 10 to 1000, with and without --plan-end forecast --forecast 4, on 100 PCT dev sequences.
      [[ -f pct-dev.csv ]] || "$B" gen --preset pct-discrete --n 150000 --seed 2 > pct-dev.csv
      dev="--stream pct-dev.csv --bin 10x10x10 --window 150 --stride 150 --limit 100 --model $M/pct-discrete.json --threads $TH"
      for f in 0 4; do for n in 10 30 100 300 1000; do
        [[ -f pct-n$n-f$f.csv ]] || "$B" eval $dev --methods mpc --trials $n --plan-end forecast --forecast $f --per-window pct-n$n-f$f.csv > pct-n$n-f$f.txt
      done; done
      for f in 0 4; do python3 "$here/paired.py" n100=pct-n100-f0.csv n30=pct-n30-f$f.csv n300=pct-n300-f$f.csv n1000=pct-n1000-f$f.csv --against n100 --block 150; done
      ;;
    plan-end)
      # The plan-end options of `--plan-end` on every dev set at n = 100, and the default's
      # (run) trials n; each against the paper's value and the baselines, over blocks.
      cpx="--stream cp-test.csv --model cp-iid.json --threads $TH --limit 300"
      pctx="--stream pct-dev.csv --bin 10x10x10 --window 150 --stride 150 --limit 100 --model $M/pct-discrete.json --threads $TH"
      jdx="--stream jd-dev.csv --limit 100 --threads $TH"
      e cpV-base $cpx --methods policy,policy-reorder,mpc --plan-end paper --trials 100
      e cpR-base $cpx --setting realistic --methods policy,policy-reorder,mpc --plan-end paper --trials 100
      e jd-base $jdx --methods policy,policy-reorder,mpc --plan-end paper --trials 100
      e pct-paper $pctx --methods mpc --plan-end paper --trials 100
      for end in forecast run blend mix; do
        e cpV-$end $cpx --methods mpc --plan-end $end --forecast 4 --trials 100
        e jd-$end $jdx --methods mpc --plan-end $end --forecast 4 --trials 100
        e pct-$end $pctx --methods mpc --plan-end $end --forecast 4 --trials 100
        [[ $end == mix ]] || e cpR-$end $cpx --setting realistic --methods mpc --plan-end $end --forecast 4 --trials 100
      done
      for n in 10 30 50 300 1000; do
        e pct-run-n$n $pctx --methods mpc --plan-end run --forecast 4 --trials $n
        [[ $n -ge 300 ]] && continue
        e cpV-run-n$n $cpx --methods mpc --plan-end run --forecast 4 --trials $n
        e cpR-run-n$n $cpx --setting realistic --methods mpc --plan-end run --forecast 4 --trials $n
        e jd-run-n$n $jdx --methods mpc --plan-end run --forecast 4 --trials $n
      done
      # bfs against mpc at the same λ (0.5) and the same V (the paper's end), where bfs fits.
      e bfs-same --stream pct.csv --bin 10x10x10 --window 150 --stride 150 --model $M/pct-discrete.json --threads $TH --limit 10 --candidate-cap 12 --methods policy,mpc,bfs --lambda 0.5 --plan-end paper --trials 100
      for s in cpV cpR jd; do
        python3 "$here/paired.py" $s-base-pw.csv forecast=$s-forecast-pw.csv run=$s-run-pw.csv blend=$s-blend-pw.csv run50=$s-run-n50-pw.csv --against policy
        python3 "$here/paired.py" $s-base-pw.csv forecast=$s-forecast-pw.csv run=$s-run-pw.csv blend=$s-blend-pw.csv run50=$s-run-n50-pw.csv --against policy-reorder
      done
      python3 "$here/paired.py" paper=pct-paper-pw.csv forecast=pct-forecast-pw.csv run=pct-run-pw.csv blend=pct-blend-pw.csv mix=pct-mix-pw.csv --against paper --block 150
      ;;
    pct-mix-samples)
      # Stop 44: the continuations `mix` averages over (S) and their length (K), and the trials,
      # on 200 evenly spaced PCT dev sequences, each against S = 4, K = 4, 50 trials; then the best
      # on all 1000 benchmark sequences against the default and policy.
      [[ -f pct-dev.csv ]] || "$B" gen --preset pct-discrete --n 150000 --seed 2 > pct-dev.csv
      dev="--stream pct-dev.csv --bin 10x10x10 --window 150 --stride 150 --limit 200 --model $M/pct-discrete.json --threads $TH --methods mpc --plan-end mix"
      for run in "mixA 50 4 4" "mixB 100 4 4" "mixC 50 8 4" "mixD 50 4 8" "mixH 50 8 2" "mixG 50 16 2" "mixF 50 16 4" "mixI 50 32 4" "mixJ 100 16 4"; do
        read -r out n S K <<< "$run"
        e $out $dev --trials $n --mix-samples $S --forecast $K
      done
      python3 "$here/paired.py" A=mixA-pw.csv B=mixB-pw.csv C=mixC-pw.csv D=mixD-pw.csv H=mixH-pw.csv G=mixG-pw.csv F=mixF-pw.csv I=mixI-pw.csv J=mixJ-pw.csv --against A --block 150
      python3 "$here/paired.py" F=mixF-pw.csv I=mixI-pw.csv J=mixJ-pw.csv --against F --block 150
      bench="--stream pct.csv --bin 10x10x10 --window 150 --stride 150 --model $M/pct-discrete.json --threads $TH"
      e pct-bench-base $bench --methods policy,mpc
      e pct-bench-s16 $bench --methods mpc --plan-end mix --mix-samples 16
      for ref in mpc policy; do python3 "$here/paired.py" pct-bench-base-pw.csv mix-s16=pct-bench-s16-pw.csv --against $ref --block 150; done
      ;;
    pct-end-moves)
      # Stop 45: the placements a continuation's parcel tries (--end-moves M), λ, the leaf's
      # value and c on 200 PCT dev sequences with mix (S = 4, against mixA; S = 16, against
      # mixF), and mix over GOPT's prior and critic (mpc-gopt); then mpc-gopt with S = 16 and 32 on
      # all 1000 benchmark sequences against the default mpc and policy. Run it after
      # pct-mix-samples, whose mixA, mixF and pct-bench-base runs it compares with.
      [[ -f pct-dev.csv ]] || "$B" gen --preset pct-discrete --n 150000 --seed 2 > pct-dev.csv
      dev="--stream pct-dev.csv --bin 10x10x10 --window 150 --stride 150 --limit 200 --model $M/pct-discrete.json --threads $TH --plan-end mix --forecast 4 --trials 50"
      for run in "emM2 4 --end-moves 2" "emM3 4 --end-moves 3" "emM5 4 --end-moves 5" "emM8 4 --end-moves 8" \
        "emL1 4 --lambda 0.25" "emL2 4 --leaf mix" "emL3 4 --c-puct 2" "emFL 16 --lambda 0.25" "emFM2 16 --end-moves 2"; do
        read -r out S flags <<< "$run"
        # shellcheck disable=SC2086
        e $out $dev --methods mpc --mix-samples $S $flags
      done
      for S in 4 16 32; do e emG$S $dev --methods mpc-gopt --gopt-model $M/gopt-pct-discrete.json --mix-samples $S; done
      python3 "$here/paired.py" A=mixA-pw.csv M2=emM2-pw.csv M3=emM3-pw.csv M5=emM5-pw.csv M8=emM8-pw.csv L1=emL1-pw.csv L2=emL2-pw.csv L3=emL3-pw.csv G4=emG4-pw.csv --against A --block 150
      python3 "$here/paired.py" F=mixF-pw.csv FL=emFL-pw.csv FM2=emFM2-pw.csv G16=emG16-pw.csv G32=emG32-pw.csv --against F --block 150
      python3 "$here/paired.py" G16=emG16-pw.csv G32=emG32-pw.csv --against G16 --block 150
      bench="--stream pct.csv --bin 10x10x10 --window 150 --stride 150 --model $M/pct-discrete.json --threads $TH"
      for S in 16 32; do e pct-bench-g$S $bench --methods mpc-gopt --gopt-model $M/gopt-pct-discrete.json --plan-end mix --mix-samples $S; done
      for ref in mpc policy; do python3 "$here/paired.py" pct-bench-base-pw.csv mix-s16=pct-bench-s16-pw.csv gopt-s16=pct-bench-g16-pw.csv gopt-s32=pct-bench-g32-pw.csv --against $ref --block 150; done
      ;;
    pct-set)
      # Stop 46: models/pct-set.json carries stop 45's PCT setting (mpc-gopt, mix, S = 32, the
      # GOPT prior); with no other flag it packs all 1000 benchmark sequences window for window
      # as pct-end-moves' flagged run did (run it after pct-end-moves).
      e pct-bench-set --stream pct.csv --bin 10x10x10 --window 150 --stride 150 --model $M/pct-set.json --threads $TH --methods mpc-gopt
      cmp pct-bench-set-pw.csv pct-bench-g32-pw.csv && echo "pct-set: every window as the flags packed it"
      ;;
    jd-critic-s16)
      # Stop 46: a fourth search critic (seed 16, 2,400 s; models/README.md), beside the three
      # compiled-in ones and alone, on 100 windows of each jd set, against the default (stage
      # jd-every's runs are all windows; these are --limit 100).
      [[ -f jd-dev.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 11 > jd-dev.csv
      [[ -f jd-iid.csv ]] || "$B" gen --preset jd-like --iid --n 50000 --seed 100 > jd-iid.csv
      [[ -f search-critic-s16.json ]] || RAYON_NUM_THREADS=1 "$B" train --train jd-iid.csv --init $M/default.json --teacher $M/default.json --teacher-search 50 --fit-critic --critic-backbone --episodes runs --episodes-per-update 16 --val-episodes 64 --budget-s 2400 --seed 16 --lr 3e-4 --out search-critic-s16.json
      three="--critic $M/search-critic.json --critic $M/search-critic-s14.json --critic $M/search-critic-s15.json"
      for s in dev shift; do
        e s16-def-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc
        e s16-four-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc $three --critic search-critic-s16.json
        e s16-one-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc --critic search-critic-s16.json
        python3 "$here/paired.py" three=s16-def-$s-pw.csv four=s16-four-$s-pw.csv s16=s16-one-$s-pw.csv --against three
      done
      ;;
    jd-k8)
      # Stop 46: longer continuations with the search critics (they were chosen, K = 4, with
      # the prior's own critic at stop 37): K = 2 and 8 at the default 50 trials, and K = 8 at
      # 35 trials (about the default's time), on 100 windows of each jd set against the
      # default; then K = 8 at 35 trials on every window of both (against stage jd-every's
      # policy rows).
      [[ -f jd-dev.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 11 > jd-dev.csv
      for s in dev shift; do
        e s16-def-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc
        e k2-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc --forecast 2
        e k8-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc --forecast 8
        e k8t35-$s --stream jd-$s.csv --threads $TH --limit 100 --methods mpc --forecast 8 --trials 35
        python3 "$here/paired.py" three=s16-def-$s-pw.csv k2=k2-$s-pw.csv k8=k8-$s-pw.csv k8t35=k8t35-$s-pw.csv --against three
        e all-k8t35-$s --stream jd-$s.csv --threads $TH --methods mpc --forecast 8 --trials 35
        for m in policy mpc; do awk -F, -v m=$m 'NR == 1 || $1 == m' jd-every-$s-pw.csv > jd-every-$s-$m-pw.csv; done
        python3 "$here/paired.py" policy=jd-every-$s-policy-pw.csv default=jd-every-$s-mpc-pw.csv k8t35=all-k8t35-$s-pw.csv --against policy
        python3 "$here/paired.py" default=jd-every-$s-mpc-pw.csv k8t35=all-k8t35-$s-pw.csv --against default
      done
      ;;
    jd-k8-rest)
      # Stop 47: what `--forecast 8 --trials 35` had not been run on before it became the
      # compiled-in set's (models/default-set.json): every Realistic window of both jd sets
      # (against stage jd-every-real's rows), jd-foreign (stage jd-foreign's stream), mpc-gopt
      # on 100 jd-dev windows, and the n sweep at K = 8 on 100 jd-dev windows. The flags name
      # both settings, so the stage measures the same before and after the change.
      [[ -f jd-dev.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 11 > jd-dev.csv
      [[ -f br5.csv ]] || "$B" gen --preset br --n 5000 --seed 5 > br5.csv
      [[ -f jd-foreign.csv ]] || python3 "$here/mix_batches.py" jd-shift.csv br5.csv 4 3000 jd-foreign.csv
      k4="--forecast 4 --trials 50"
      k8="--forecast 8 --trials 35"
      for s in dev shift; do
        e real-k8t35-$s --stream jd-$s.csv --threads $TH --setting realistic --methods mpc $k8
        for m in policy mpc; do awk -F, -v m=$m 'NR == 1 || $1 == m' jd-every-real-$s-pw.csv > jd-every-real-$s-$m-pw.csv; done
        python3 "$here/paired.py" policy=jd-every-real-$s-policy-pw.csv k4=jd-every-real-$s-mpc-pw.csv k8t35=real-k8t35-$s-pw.csv --against policy
        python3 "$here/paired.py" k4=jd-every-real-$s-mpc-pw.csv k8t35=real-k8t35-$s-pw.csv --against k4
      done
      fo="--stream jd-foreign.csv --limit 600 --threads $TH"
      e fo-k4 $fo --methods policy,mpc $k4
      e fo-k8t35 $fo --methods mpc $k8
      for m in policy mpc; do awk -F, -v m=$m 'NR == 1 || $1 == m' fo-k4-pw.csv > fo-k4-$m-pw.csv; done
      python3 "$here/paired.py" policy=fo-k4-policy-pw.csv k4=fo-k4-mpc-pw.csv k8t35=fo-k8t35-pw.csv --against policy
      python3 "$here/paired.py" k4=fo-k4-mpc-pw.csv k8t35=fo-k8t35-pw.csv --against k4
      e g-k4 --stream jd-dev.csv --limit 100 --threads $TH --methods mpc-gopt $k4
      e g-k8t35 --stream jd-dev.csv --limit 100 --threads $TH --methods mpc-gopt $k8
      python3 "$here/paired.py" k4=g-k4-pw.csv k8t35=g-k8t35-pw.csv --against k4
      for n in 10 30 35 50 100 300 1000; do
        e sw-k8-n$n --stream jd-dev.csv --limit 100 --threads $TH --methods mpc --forecast 8 --trials $n
      done
      # The time, on its own (nothing else may run): four rounds, the two settings alternated.
      for r in 1 2 3 4; do for st in virtual realistic; do
        RAYON_NUM_THREADS=1 "$B" eval --stream jd-shift.csv --limit 50 --threads 1 --setting $st --methods mpc $k4 | tail -n 1
        RAYON_NUM_THREADS=1 "$B" eval --stream jd-shift.csv --limit 50 --threads 1 --setting $st --methods mpc $k8 | tail -n 1
      done; done
      python3 "$here/paired.py" n300=sw-k8-n300-pw.csv n10=sw-k8-n10-pw.csv n30=sw-k8-n30-pw.csv n35=sw-k8-n35-pw.csv n50=sw-k8-n50-pw.csv n100=sw-k8-n100-pw.csv n1000=sw-k8-n1000-pw.csv --against n300
      ;;
    jd-pareto-k8)
      # Stop 48: the Pareto figure's series of the compiled-in set (K = 8 at n trials, the
      # search critics) on 100 jd-dev windows, both settings, with the paper's value over the
      # same critics, mcts, policy and policy-reorder in Realistic. n = 300 and 1000 in Virtual
      # take their utilization from stage jd-k8-rest's sweep and their time from 20 windows.
      # The ms column of docs/experiments/pareto.csv is each report's median; the evals ran one
      # at a time or beside one other.
      [[ -f jd-dev.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 11 > jd-dev.csv
      V="--stream jd-dev.csv --limit 100 --threads $TH"
      R="$V --setting realistic"
      for n in 10 30 35 100; do e pk8-v-n$n $V --methods mpc --trials $n; done
      for n in 300 1000; do e pk8-v-n$n-t --stream jd-dev.csv --limit 20 --threads $TH --methods mpc --trials $n; done
      for n in 10 30 35 100 300 1000; do e pk8-r-n$n $R --methods mpc --trials $n; done
      for n in 10 30 35 100 300 1000; do e pk8-r-paper-n$n $R --methods mpc --trials $n --plan-end paper; done
      for n in 10 30 100 300 1000; do e pk8-v-paper-n$n $V --methods mpc --trials $n --plan-end paper; done
      e pk8-v-mcts $V --methods mcts --trials 100
      e pk8-r-mcts $R --methods mcts --trials 100
      e pk8-r-base $R --methods policy,policy-reorder
      python3 "$here/paired.py" n35=pk8-r-n35-pw.csv n10=pk8-r-n10-pw.csv n30=pk8-r-n30-pw.csv n100=pk8-r-n100-pw.csv n300=pk8-r-n300-pw.csv n1000=pk8-r-n1000-pw.csv --against n35
      ;;
    cp-pareto-set)
      # Stop 48: the case-pick panels' series of cp-set.json (models/README.md: cp-iid.json, and
      # the critics rebuilt by their round counts), the default and the paper's value over the
      # same set, on the 300 cp-test windows, with policy and policy-reorder timed beside them.
      # Needs cp-train.csv, cp-test.csv and the set's files in $W (stage cp-forecast writes the
      # data).
      C="--stream cp-test.csv --model cp-set.json --threads $TH --limit 300"
      for st in virtual realistic; do
        e cps-$st-base $C --setting $st --methods policy,policy-reorder
        for n in 10 30 100 300 1000; do
          e cps-$st-n$n $C --setting $st --methods mpc --trials $n
          e cps-paper-$st-n$n $C --setting $st --methods mpc --trials $n --plan-end paper
        done
      done
      ;;
    pct-set-nsweep)
      # Stop 48: the n sweep of models/pct-set.json's setting (mpc-gopt, mix S = 32, K = 4) on
      # 40 evenly spaced PCT dev sequences.
      [[ -f pct-dev.csv ]] || "$B" gen --preset pct-discrete --n 150000 --seed 2 > pct-dev.csv
      for n in 10 30 100 300 1000; do
        e pset-n$n --stream pct-dev.csv --bin 10x10x10 --window 150 --stride 150 --model $M/pct-set.json --limit 40 --threads $TH --methods mpc-gopt --trials $n
      done
      python3 "$here/paired.py" n300=pset-n300-pw.csv n10=pset-n10-pw.csv n30=pset-n30-pw.csv n100=pset-n100-pw.csv n1000=pset-n1000-pw.csv --against n300
      ;;
    jd-every-real)
      # Stop 45: the default against policy on every window of both jd sets in Realistic
      # (λ = 0.25, gripper 20x20, margin 5), one core.
      [[ -f jd-dev.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 11 > jd-dev.csv
      for s in shift dev; do e jd-every-real-$s --stream jd-$s.csv --threads $TH --setting realistic --methods policy,mpc --json jd-every-real-$s.json; done
      ;;
    jd-every)
      # Stop 44: the default (`run` at 50 trials, the search critics) against policy on every
      # window of both jd sets (2,401 each), one core.
      [[ -f jd-dev.csv ]] || "$B" gen --preset jd-like --n 2500 --seed 11 > jd-dev.csv
      for s in shift dev; do e jd-every-$s --stream jd-$s.csv --threads $TH --methods policy,mpc --json jd-every-$s.json; done
      ;;
    cp-forecast)
      # The case-pick time split, 300 windows: the paper's value, reordering, and the forecast.
      for m in iid stream; do
        [[ -f cp-$m.json ]] || "$B" train --train cp-train.csv --out cp-$m.json --budget-s 2700 --updates 700 --seed 1 --episodes $m
        [[ -f cp-$m-pw.csv ]] || "$B" eval --stream cp-test.csv --threads $TH --model cp-$m.json --limit 300 $old --methods policy,mpc,policy-reorder --per-window cp-$m-pw.csv
      done
      [[ -f cp-iid-f4-pw.csv ]] || "$B" eval --stream cp-test.csv --model cp-iid.json --threads $TH --limit 300 --methods mpc --plan-end forecast --forecast 4 --trials 100 --per-window cp-iid-f4-pw.csv
      [[ -f cp-iid-f4t30-pw.csv ]] || "$B" eval --stream cp-test.csv --model cp-iid.json --threads $TH --limit 300 --methods mpc --plan-end forecast --forecast 4 --trials 30 --per-window cp-iid-f4t30-pw.csv
      for ref in policy policy-reorder mpc; do python3 "$here/paired.py" cp-iid-pw.csv mpc-f4=cp-iid-f4-pw.csv f4t30=cp-iid-f4t30-pw.csv --against $ref; done
      ;;
    pct-t1)
      $T "$B" pct-t1.md --settings virtual -- $pct $pct_gopt --limit "$PCT_LIMIT" --methods "$t1"
      $T "$B" pct-t1-real.md --settings realistic --realistic-args "$pct_real" -- $pct $pct_gopt --limit "$PCT_LIMIT2" --methods "$t1"
      ;;
    pct-1000)
      # The target's own run: policy and mpc on all 1000 sequences; then GOPT's two planners
      # on the same 1000, with the distilled model (Table 1's GOPT line).
      $T "$B" pct-1000.md --settings virtual -- $pct --methods policy,mpc
      $T "$B" pct-1000-gopt.md --settings virtual -- $pct $pct_gopt --methods gopt,mpc-gopt
      ;;
    pct-t2)
      $T "$B" pct-t2.md --realistic-args "$pct_real" -- $pct --limit "$PCT_LIMIT2" --methods "$t2"
      ;;
    pct-bfs)
      # The exhaustive search where it fits: 10 sequences, N = 4, 12 candidates per parcel.
      $T "$B" pct-bfs.md --settings virtual -- $pct --limit 10 --candidate-cap 12 --methods policy,mpc,bfs
      ;;
    jd-t1)
      $T "$B" jd-t1.md -- $jd $jd_gopt --limit "$JD_LIMIT" --methods "$t1"
      ;;
    jd-t2)
      $T "$B" jd-t2.md -- $jd --limit "$JD_LIMIT" --methods "$t2"
      ;;
    jd-all)
      # The targets' own run: the methods they name on every window of the stream (2,401).
      $T "$B" jd-all.md -- $jd $jd_gopt --methods policy,mpc,gopt,mpc-gopt
      ;;
    jd-t2-all)
      # Table 2's learned searches on every window (Virtual), compared window by window: eval
      # prints each against policy, paired.py each against mpc.
      $T "$B" jd-t2-all.md --settings virtual -- $jd --methods policy,mpc,mpc-no-sapuct,mpc-no-wsp,mcts \
        --per-window jd-t2-all.csv
      python3 "$here/paired.py" jd-t2-all.csv --against mpc
      ;;
    jd-forecast)
      # --plan-end forecast --forecast 4 against the paper's value on 600 evenly spaced windows (Virtual).
      $T "$B" jd-f0.md --settings virtual -- $jd --limit 600 --methods policy,mpc --per-window jd-f0.csv
      $T "$B" jd-f4.md --settings virtual -- $jd0 $f4 --trials 100 --limit 600 --methods mpc --per-window jd-f4.csv
      python3 "$here/paired.py" jd-f0.csv mpc-forecast-4=jd-f4.csv --against policy
      python3 "$here/paired.py" jd-f0.csv mpc-forecast-4=jd-f4.csv --against mpc
      # At 30 trials, where a decision takes less than mpc's at 100 (benches/planner.rs).
      $T "$B" jd-f4t30.md --settings virtual -- $jd0 $f4 --trials 30 --limit 600 --methods mpc --per-window jd-f4t30.csv
      python3 "$here/paired.py" jd-f0.csv mpc-forecast-4-n30=jd-f4t30.csv --against mpc
      # --plan-end forecast --forecast 4 --trials 30 on every window, against policy's and the ablations' rows (jd-t2-all).
      $T "$B" jd-f4t30-all.md --settings virtual -- $jd0 $f4 --trials 30 --methods mpc --per-window jd-f4t30-all.csv
      [[ -f jd-t2-all.csv ]] && python3 "$here/paired.py" jd-t2-all.csv mpc-forecast-4-n30=jd-f4t30-all.csv --against policy
      # ... and at 100 trials, on two threads (the numbers do not depend on it).
      $T "$B" jd-f4-all.md --settings virtual -- ${jd0/--threads $TH/--threads 2} $f4 --trials 100 --methods mpc --per-window jd-f4-all.csv
      [[ -f jd-t2-all.csv ]] && python3 "$here/paired.py" jd-t2-all.csv mpc-forecast-4=jd-f4-all.csv --against policy
      # The same in Realistic, and over GOPT's prior and critic (Virtual), on the same windows.
      $T "$B" jd-f0-real.md --settings realistic -- $jd --limit 600 --methods policy,mpc --per-window jd-f0-real.csv
      $T "$B" jd-f4-real.md --settings realistic -- $jd0 $f4 --trials 100 --limit 600 --methods mpc --per-window jd-f4-real.csv
      python3 "$here/paired.py" jd-f0-real.csv mpc-forecast-4=jd-f4-real.csv --against policy
      python3 "$here/paired.py" jd-f0-real.csv mpc-forecast-4=jd-f4-real.csv --against mpc
      $T "$B" jd-f0-gopt.md --settings virtual -- $jd $jd_gopt --limit 600 --methods gopt,mpc-gopt --per-window jd-f0-gopt.csv
      $T "$B" jd-f4-gopt.md --settings virtual -- $jd0 $f4 --trials 100 $jd_gopt --limit 600 --methods mpc-gopt --per-window jd-f4-gopt.csv
      python3 "$here/paired.py" jd-f0-gopt.csv mpc-gopt-forecast-4=jd-f4-gopt.csv --against gopt
      python3 "$here/paired.py" jd-f0-gopt.csv mpc-gopt-forecast-4=jd-f4-gopt.csv --against mpc-gopt
      ;;
    pct-forecast)
      # --plan-end forecast --forecast 4 where the parcels are i.i.d. (no runs): 200 evenly
      # spaced PCT sequences (--limit takes evenly spaced windows).
      pct_f0
      $T "$B" pct-f4.md --settings virtual -- $pct0 $f4 --trials 100 --limit 200 --methods mpc --per-window pct-f4.csv
      python3 "$here/paired.py" pct-f0.csv mpc-forecast-4=pct-f4.csv --against mpc
      ;;
    pct-lookahead)
      # The PCT benchmark's 0.80 against the queue's length and the trials ("How much of the
      # stream the Shift target needs in view"): the same 200 sequences as pct-forecast, mpc
      # with N = 5, 6, 8, 16 and with 1000 trials at N = 4, each paired against pct-f0's policy.
      pct_f0
      for n in 5 6 8 16; do
        $T "$B" "pct-la$n.md" --settings virtual -- $pct --limit 200 --methods mpc --lookahead "$n" --per-window "pct-la$n.csv"
      done
      $T "$B" pct-t1000.md --settings virtual -- $pct0 $paper --trials 1000 --limit 200 --methods mpc --per-window pct-t1000.csv
      python3 "$here/paired.py" pct-f0.csv n5=pct-la5.csv n6=pct-la6.csv n8=pct-la8.csv n16=pct-la16.csv \
        t1000=pct-t1000.csv --against policy --block 150
      ;;
    jd-headroom)
      # What more of the stream in view would give in Shift: every Shift window of jd-shift.csv
      # (480, by the model's table) cut out as a stream of its own (shift_windows.py, from the
      # policy's all-window rows), then mpc with the queue of N = 4, 8, 12, 16
      # parcels and with --plan-end forecast --forecast 4, against policy; mpc-gopt with N = 4, 8, 16 against gopt.
      # In Realistic N = 4 and 8. The "overall" columns of these runs are the Shift windows.
      [[ -f jd-policy-all.csv ]] || "$B" eval $jd --methods policy --per-window jd-policy-all.csv > /dev/null
      python3 "$here/shift_windows.py" jd-policy-all.csv jd-shift.csv 100 jd-shift-windows.csv
      hr0="--stream jd-shift-windows.csv --window 100 --stride 100 --threads $TH"
      hr="$hr0 $old"
      $T "$B" hr-n4.md --settings virtual -- $hr --methods policy,mpc --per-window hr-n4.csv
      $T "$B" hr-f4.md --settings virtual -- $hr0 $f4 --trials 100 --methods mpc --per-window hr-f4.csv
      for n in 8 12 16; do
        $T "$B" "hr-n$n.md" --settings virtual -- $hr --methods mpc --lookahead "$n" --per-window "hr-n$n.csv"
      done
      python3 "$here/paired.py" hr-n4.csv mpc-f4=hr-f4.csv mpc-n8=hr-n8.csv mpc-n12=hr-n12.csv mpc-n16=hr-n16.csv \
        --against policy
      $T "$B" hr-g4.md --settings virtual -- $hr $jd_gopt --methods gopt,mpc-gopt --per-window hr-g4.csv
      for n in 8 16; do
        $T "$B" "hr-g$n.md" --settings virtual -- $hr $jd_gopt --methods mpc-gopt --lookahead "$n" --per-window "hr-g$n.csv"
      done
      python3 "$here/paired.py" hr-g4.csv mpc-gopt-n8=hr-g8.csv mpc-gopt-n16=hr-g16.csv --against gopt
      $T "$B" hr-r4.md --settings realistic -- $hr --methods policy,mpc --per-window hr-r4.csv
      $T "$B" hr-r8.md --settings realistic -- $hr --methods mpc --lookahead 8 --per-window hr-r8.csv
      python3 "$here/paired.py" hr-r4.csv mpc-n8=hr-r8.csv --against policy
      ;;
    jd-foreign)
      # A shift to parcels the model never saw: jd-shift.csv's batches with a Bischoff-Ratcliff
      # batch after every fourth (mix_batches.py), 600 windows; the same models as jd-t1.
      [[ -f br5.csv ]] || "$B" gen --preset br --n 5000 --seed 5 > br5.csv
      [[ -f jd-foreign.csv ]] || python3 "$here/mix_batches.py" jd-shift.csv br5.csv 4 3000 jd-foreign.csv
      fo0="--stream jd-foreign.csv --limit 600 --threads $TH"
      fo="$fo0 $old"
      $T "$B" fo-v.md --settings virtual -- $fo --methods policy,mpc --per-window fo-v.csv
      $T "$B" fo-f4.md --settings virtual -- $fo0 $f4 --trials 100 --methods mpc --per-window fo-f4.csv
      for ref in policy mpc; do python3 "$here/paired.py" fo-v.csv mpc-forecast-4=fo-f4.csv --against $ref; done
      $T "$B" fo-g.md --settings virtual -- $fo $jd_gopt --methods gopt,mpc-gopt --per-window fo-g.csv
      python3 "$here/paired.py" fo-g.csv --against gopt
      $T "$B" fo-r.md --settings realistic -- $fo --methods policy,mpc --per-window fo-r.csv
      ;;
    cp-t1)
      $T "$B" cp-t1.md -- $cp --limit "$CP_LIMIT" --methods "${t1//gopt,mpc-gopt,/}"
      ;;
    cp-t2)
      $T "$B" cp-t2.md -- $cp --limit "$CP_LIMIT" --methods "$t2"
      ;;
    jd-sweeps)
      PACKLINE=$B bash "$repo/docs/experiments/scalability.sh" jd-shift.csv "$M/default.json" sweeps --limit "$SWEEP_LIMIT" --threads "$TH"
      ;;
    gen)
      # GOPT's generalisation: the 10^3 models on other bins (--allow-other-bin).
      for b in 8x8x8 12x12x12 10x10x15; do
        $T "$B" "gen-$b.md" --settings virtual -- --stream pct.csv --bin "$b" --window 150 --stride 150 --limit 200 \
          --model "$M/pct-discrete.json" --gopt-model "$M/gopt-pct-discrete.json" --allow-other-bin --threads "$TH" \
          --methods dbl,policy,gopt
      done
      ;;
    *) echo "unknown stage $stage" >&2; exit 2 ;;
  esac
done
