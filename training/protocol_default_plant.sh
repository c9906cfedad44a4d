#!/usr/bin/env bash
# Issue 28 item 5: the declared protocol (docs/results/train-mission.md, "Declared protocol on
# the default plant"), run as written. From the repository root; every step is skipped when its
# output is already there, so rerunning the script resumes (training resumes its own trials).
#   bash training/protocol_default_plant.sh [SEED ...]        (default: 30 31 32)
set -euo pipefail
ODIN=${ODIN:-odin-mj}
PY=${PY:-python}
P=runs/p5
SEEDS=${*:-30 31 32}
REPORT="--paths random:30 --path-seed 2026 --coordinators hybrid --seeds 1 --seconds 600 --workers 2 --no-progress"
TUNE="--paths random:10 --path-seed 1 --coordinators hybrid --seeds 1 --seconds 600 --workers 2 --no-progress"

bench() {  # bench OUT ARGS...: one benchmark, skipped when OUT/benchmark.json exists
  local out=$1; shift
  [ -f "$out/benchmark.json" ] || $ODIN benchmark "$@" --out "$out"
}

# the selection rule's scale: the shipped (separately trained) weights on the tuning set
bench $P/eval/tune-shipped $TUNE
for S in $SEEDS; do
  for R in dof beh; do
    case $R in
      dof) L=(--learner sonql-mirror) ;;
      beh) L=(--learner sonql-gap --learner-set 'network_per="behavior"') ;;
    esac
    RUN=$P/$R-s$S
    [ -f $RUN/convergence.json ] || $ODIN train mission --trials 13 --episodes 8 --workers 2 \
      --seed $S --mission-path default,train-x,train-y,train-z "${L[@]}" --out $RUN
    for T in $RUN/trials/trial_*; do
      K=${T##*_}
      bench $P/eval/$R-s$S/report-t$K $REPORT --weights $T
    done
    for T in $RUN/trials/trial_*; do
      K=${T##*_}
      bench $P/eval/$R-s$S/tune-t$K $TUNE --weights $T
    done
    $PY training/validation_pick.py --reference $P/eval/tune-shipped/benchmark.json \
      $P/eval/$R-s$S/tune-t*/benchmark.json > $P/eval/$R-s$S/pick.txt
  done
done
