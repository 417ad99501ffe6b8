#!/usr/bin/env bash
# The seven results of the paper on this machine: every job of jobs/ as a full comparison
# (algo1, base, direct, oracle, base_fair), 3 training seeds, at budgets that fit 2 CPUs,
# and one control run (Dummy-Pendulum with F1 baselines).
# Usage: scripts/reproduce.sh [JOB ...]   (default: all seven; runs/ keeps the checkpoints,
# docs/results/<job>/ gets the report, the exact command and the wall time)
set -uo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 RAY_USAGE_STATS_ENABLED=0 PYTHONUNBUFFERED=1
PY=.venv/bin/python
COMMON=(--set "experiment.seeds=[0,1,2]" --set tree.budget=proportional)

declare -A EXTRA=(
  [dummy-pendulum]="training.env_steps=100000"
  [transformation-pendulum]="training.env_steps=100000"
  [dummy-cartpole]="training.env_steps=40000"
  [transformation-cartpole]="training.env_steps=40000"
  [dummy-acrobot]="training.env_steps=40000"
  [transformation-acrobot]="training.env_steps=40000"
  [contextual-asset-allocation]="training.env_steps=30000 experiment.algorithms=[ppo,a2c,appo]"
  # The control: baselines with Algorithm 1's F1 critic (algo1 vs oracle = the clustering).
  [dummy-pendulum-f1-baselines]="training.env_steps=100000 experiment.baseline_architecture=f1 experiment.methods=[algo1,base,oracle]"
)
declare -A JOBFILE=([dummy-pendulum-f1-baselines]=dummy-pendulum)
ORDER=(dummy-pendulum transformation-pendulum dummy-cartpole transformation-cartpole
       dummy-acrobot transformation-acrobot contextual-asset-allocation
       dummy-pendulum-f1-baselines)

for job in "${@:-${ORDER[@]}}"; do
  args=("${COMMON[@]}")
  for kv in ${EXTRA[$job]}; do args+=(--set "$kv"); done
  out=docs/results/$job
  mkdir -p "$out" runs/results
  file=jobs/${JOBFILE[$job]:-$job}.yaml
  cmd=(python -m ctxtree run "$file" --run-dir "runs/results/$job" "${args[@]}")
  echo "== $job: ${cmd[*]}"
  start=$(date +%s)
  $PY -m ctxtree run "$file" --run-dir "runs/results/$job" "${args[@]}" \
    > "runs/results/$job.out" 2> "runs/results/$job.log"
  rc=$?
  wall=$(( $(date +%s) - start ))
  $PY -m ctxtree report "runs/results/$job" --out "$out" > /dev/null
  {
    echo "# $job: how this report was made"
    echo
    echo '```bash'
    echo "${cmd[*]}"
    echo "python -m ctxtree report runs/results/$job --out $out"
    echo '```'
    echo
    echo "exit status $rc, wall time $((wall / 60)) min $((wall % 60)) s on $(getconf _NPROCESSORS_ONLN) CPUs, $(date -u +%F)"
  } > "$out/RUN.md"
  echo "== $job: exit $rc, $wall s"
done
