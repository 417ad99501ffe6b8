#!/usr/bin/env bash
# The seven results of the paper on this machine, at budgets where pi_base has converged.
#
# 1. Pilots, one per env family: pi_base with both critics (base, base-f1), 5 seeds, at a long
#    budget; scripts/converged_budget.py reads where their mean learning curve makes 90% of
#    its gain (rounded up to 10k env steps) -> docs/results/budgets/<family> (committed, so a
#    fresh checkout does not rerun a pilot).
# 2. The seven comparisons (every method, each baseline with the F0 and the F1 critic, both
#    protocols, training and held-out contexts), 5 training seeds, at that budget per
#    full-data policy, tree.budget proportional with a floor of a quarter budget per node,
#    the paper's tree (PAPER_TREE: prune on, children judged against the parent as it stands).
# 3. Prune off, for the jobs in NOPRUNE (the same comparison with tree.prune=false).
# 4. With EARNED=1, each job also as <job>-earned: the tree whose children earn their budget
#    (EARNED_TREE below: judged early against the continued parent, partial undo, the net
#    gain's interval) beside the paper's tree, the same seeds and budgets. It trains only
#    what its verdict needs (algo1, base F1 and the fair F1 base, EARNED_METHODS): the other
#    baselines are the paper tree's run's, the same seeds and budgets.
#    SKIP_NOPRUNE=1 leaves out step 3.
# 5. With POOLED=1, each job also as <job>-pooled: the earned tree whose children stay when
#    their mean is ahead of the continued parent (tree.keep_child=ahead), so that a split
#    pays on the pooled net gain's interval alone (EARNED_METHODS as in step 4).
# 6. With SPREAD=1, each job also as <job>-spread: the pooled tree judged against the better
#    of two continuations (other training seeds), its net gain's interval above their spread
#    (tree.continuations=2, tree.noise_margin=spread: a gain no larger than retraining's luck
#    is not taken for one).
# 7. With LATE=1, each job also as <job>-late: the pooled tree judged after the children's
#    whole budget (tree.judge_at=1.0) against the parent continued for as many env steps:
#    what early judgement at half the budget gives up where a gain shows late in training.
# 8. With MATCHED=1, each job also as <job>-matched: the late tree with the paper's children
#    (tree.init=scratch, not the continued parent): the paper's tree judged after the whole
#    budget against the compute-matched alternative; beside the late tree it isolates how the
#    children start. With judge_against=best it was ctxtree's default tree from 2026-12-21 to
#    2026-12-24.
# 9. With BEST=1, each finished <job>-matched also as <job>-best: its trees judged again
#    against the continuation, or the parent as it stands where significantly ahead of it
#    (tree.judge_against=best), and Algorithm 1 evaluated again, from the matched run's
#    checkpoints, no training (scripts/rejudge.py: the matched tree judges after its
#    children's whole budget, so the replay is what a run with that setting trains and plays).
# 10. With FRESH=1, each job also as <job>-fresh: ctxtree's default tree from 2026-12-21 to
#    2026-12-24 (BEST_TREE: the matched tree judged against the best of parent and
#    continuation) trained for real on seeds 5-9 (FRESH_SEEDS), which no variant or default
#    was chosen on: the out-of-sample check of that default.
# 11. With PAPER_FRESH=1, each job also as <job>-paper-fresh: the paper's tree (PAPER_TREE) on
#    the same fresh seeds, so that the default is set beside it out of sample too.
# 12. With PROBE_FRESH=1, each job also as <job>-probe-fresh: the probed tree (PROBE_TREE:
#    children start as the parent continued, each split probed at a quarter of their budget
#    and undone there unless ahead, the rest given back; judged in full after their whole
#    budget by the default rule) on the same fresh seeds. Its probe share was set before any
#    run of it (2026-12-23's note: 10-25%), on no seed. It becomes ctxtree's default only
#    if, on the fresh seeds of every setting that can discriminate, its algo1 - fair F1 base
#    interval is nowhere entirely below 0 and is above 0 on at least two settings (issue 25's
#    target; this rule written on 2026-12-24 before the runs on the five other settings).
# The settings that can discriminate (issue 25): the Pendulums, Dummy-Acrobot, the corrected
# transformation-acrobot-mass, dummy-cartpole-500, transformation-cartpole-500,
# transformation-cartpole-500-wide (Dummy-CartPole-500's regimes behind a transformation) and
# asset allocation; transformation-acrobot (degenerate) and the 200-step CartPoles
# (saturated) stay for the paper's tables.
#
# Every run is resumable: rerunning the script skips finished pilots, cells and reports'
# inputs, and continues an interrupted one where it stopped. runs/ is not committed, so each
# job's tables (finished cells, no checkpoints) go to docs/results/<job>/run/ after it ends and
# with `scripts/reproduce.sh --save` at any time (before a session stops); a checkout without
# runs/results/<job> starts from them (scripts/run_tables.py), training only unfinished cells.
# A job whose RUN.md records exit status 0 is skipped (its report is final); FORCE=1 reruns it.
# `scripts/reproduce.sh --reports [JOB ...]` rebuilds saved jobs' reports (default: all) from
# their tables (after a change to the report; RUN.md is kept).
# Usage: scripts/reproduce.sh [JOB ...] | --save | --reports [JOB ...]   (default: all;
# docs/results/<job>/ gets the report, the exact command and the wall time; runs/results/
# keeps the checkpoints)
set -uo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 RAY_USAGE_STATS_ENABLED=0 PYTHONUNBUFFERED=1
PY=.venv/bin/python
SEEDS="[0,1,2,3,4]"
FRESH_SEEDS="[5,6,7,8,9]"  # step 10: seeds no default was chosen on
mkdir -p runs/results docs/results/budgets

declare -A FAMILY=(
  [dummy-pendulum]=pendulum [transformation-pendulum]=pendulum
  [dummy-cartpole]=cartpole [transformation-cartpole]=cartpole
  [dummy-acrobot]=acrobot [transformation-acrobot]=acrobot
  [contextual-asset-allocation]=asset
  [transformation-acrobot-mass]=acrobot
  [dummy-cartpole-500]=cartpole500 [transformation-cartpole-500]=cartpole500
  [transformation-cartpole-500-wide]=cartpole500
)
# The pilot of each family: its job and a budget well past where SB3 and ctxtree flatten.
declare -A PILOT_JOB=([pendulum]=dummy-pendulum [cartpole]=dummy-cartpole
                      [acrobot]=dummy-acrobot [asset]=contextual-asset-allocation
                      [cartpole500]=dummy-cartpole-500)
declare -A PILOT_STEPS=([pendulum]=400000 [cartpole]=100000 [acrobot]=200000 [asset]=100000
                        [cartpole500]=300000)
# The paper's tree (its children from scratch, no probe, its judgement), named in full since
# the defaults moved off it (2026-12-21, 2026-12-24): the main run of each job is the paper's tree.
PAPER_CHILDREN=(--set tree.init=scratch --set tree.probe_at=null)
PAPER_TREE=("${PAPER_CHILDREN[@]}" --set tree.judge_against=parent --set tree.undo=whole
            --set tree.keep_child=significant --set tree.net_gain_test=point)
# The tree whose children earn their budget (docs/method.md, "Children that earn their budget").
# Its judging point is set apart so that the late tree's command names one (judge_at=1.0).
# MATCHED_TREE keeps the paper's scratch children, so how children start is set apart too.
MATCHED_JUDGE=(--set tree.judge_against=continued --set tree.undo=partial
               --set tree.net_gain_test=interval --set tree.probe_at=null)
CONTINUED_TREE=(--set tree.init=continue "${MATCHED_JUDGE[@]}")
EARNED_TREE=("${CONTINUED_TREE[@]}" --set tree.judge_at=0.5 --set tree.keep_child=significant)
POOLED_TREE=("${EARNED_TREE[@]}" --set tree.keep_child=ahead)
SPREAD_TREE=("${POOLED_TREE[@]}" --set tree.continuations=2 --set tree.noise_margin=spread)
LATE_TREE=("${CONTINUED_TREE[@]}" --set tree.keep_child=ahead --set tree.judge_at=1.0)
MATCHED_TREE=(--set tree.init=scratch "${MATCHED_JUDGE[@]}" --set tree.keep_child=ahead
              --set tree.judge_at=1.0)
PROBE_TREE=(--set tree.init=continue --set tree.probe_at=0.25)
# The default before the probed tree (2026-12-21 to 2026-12-24): the matched tree judged
# against the best of parent and continuation (step 10's run, named so that it stays that).
BEST_TREE=("${PAPER_CHILDREN[@]}")
EARNED_METHODS=(--set "experiment.methods=[algo1,base,base_fair]"
                --set "experiment.baseline_architecture=[f1]")
declare -A EXTRA=([contextual-asset-allocation]="experiment.algorithms=[ppo,a2c,appo]")
ORDER=(dummy-pendulum dummy-cartpole dummy-acrobot transformation-pendulum
       transformation-cartpole transformation-acrobot contextual-asset-allocation)
# Prune off where the prune rule undid splits (off = on where it kept every split it judged:
# Transformation-Pendulum, 5/5 seeds).
NOPRUNE=(dummy-pendulum dummy-acrobot dummy-cartpole transformation-acrobot transformation-cartpole
         contextual-asset-allocation)

log() { echo "== $(date -u +%H:%M:%S) $*"; }

# The wall time of a run over its invocations: runs/results/NAME.walls gets "start EPOCH" and
# "end EPOCH RC" per invocation; one killed before its end (a session stopped) is closed at
# its log's last write when the next invocation starts. (Lines "DATE SECONDS RC" are older.)
close_killed() {  # close_killed WALLS LOG
  if [[ -s $1 ]] && [[ $(tail -n 1 "$1") == start* ]]; then
    echo "killed $(stat -c %Y "$2") -" >> "$1"
  fi
}
wall_summary() {  # wall_summary WALLS -> "SECONDS INVOCATIONS KILLED"
  awk '$1 == "start" {s = $2}
       ($1 == "end" || $1 == "killed") && s {t += $2 - s; n++; k += ($1 == "killed"); s = 0}
       $1 ~ /^[0-9][0-9][0-9][0-9]-/ {t += $2; n++}
       END {print t + 0, n + 0, k + 0}' "$1"
}

save_tables() {  # save_tables NAME: the run's tables (finished cells) into docs/results/NAME/run
  $PY scripts/run_tables.py save "runs/results/$1" "docs/results/$1/run" \
    --walls "runs/results/$1.walls"
}
if [[ ${1:-} == --save ]]; then
  for dir in runs/results/*/; do
    name=$(basename "$dir")
    if [[ -f $dir/job.json ]]; then save_tables "$name"; fi
  done
  exit 0
fi
if [[ ${1:-} == --reports ]]; then  # saved jobs' reports again from their tables, no training
  shift
  dirs=(docs/results/*/run/)
  if (($#)); then dirs=(); for job in "$@"; do dirs+=("docs/results/$job/run/"); done; fi
  for dir in "${dirs[@]}"; do
    out=${dir%/run/}
    grep -q "^exit status 0" "$out/RUN.md" 2>/dev/null || continue  # unfinished: no report yet
    tmp=$(mktemp -d)
    $PY scripts/run_tables.py restore "$dir" "$tmp/run" --walls "$tmp/walls" > /dev/null &&
      $PY -m ctxtree report "$tmp/run" --out "$out" > /dev/null &&
      log "$(basename "$out"): report rebuilt from its tables"
    rm -rf "$tmp"
  done
  exit 0
fi

# run_and_report NAME JOBFILE ARGS...: ctxtree run + report into docs/results/NAME
run_and_report() {
  local name=$1 file=$2; shift 2
  local out=docs/results/$name walls=runs/results/$name.walls log=runs/results/$name.log
  log "$name: python -m ctxtree run $file --run-dir runs/results/$name $*"
  if [[ ! -d runs/results/$name && -d $out/run ]]; then
    $PY scripts/run_tables.py restore "$out/run" "runs/results/$name" --walls "$walls"
  fi
  close_killed "$walls" "$log"
  local start; start=$(date +%s)
  echo "start $start" >> "$walls"
  $PY -m ctxtree run "$file" --run-dir "runs/results/$name" "$@" \
    > "runs/results/$name.out" 2>> "$log"
  local rc=$? wall=$(( $(date +%s) - start ))
  echo "end $(date +%s) $rc" >> "$walls"
  rm -rf "$out" && mkdir -p "$out"  # no files of an earlier report left behind
  $PY -m ctxtree report "runs/results/$name" --out "$out" > /dev/null
  local total invocations killed
  read -r total invocations killed < <(wall_summary "$walls")
  {
    echo "# $name: how this report was made"
    echo
    echo '```bash'
    echo "python -m ctxtree run $file --run-dir runs/results/$name $*"
    echo "python -m ctxtree report runs/results/$name --out $out"
    echo '```'
    echo
    echo "exit status $rc; wall time $((total / 60)) min $((total % 60)) s over $invocations invocation(s) ($killed killed and resumed, counted to their log's last line) on $(getconf _NPROCESSORS_ONLN) CPUs (machine shared with other work), $(date -u +%F)"
  } > "$out/RUN.md"
  save_tables "$name"
  log "$name: exit $rc, $wall s"
  return $rc
}

# finished NAME: its report records success (a finished run holds nothing left to train, and
# code that changed the settings' hash since would refuse to resume it)
finished() {
  [[ -z ${FORCE:-} ]] && grep -q "^exit status 0" "docs/results/$1/RUN.md" 2>/dev/null
}

# rejudge_and_report JOB: <job>-matched judged again under judge_against=best (step 9)
rejudge_and_report() {
  local name=$1-best from=runs/results/$1-matched out=docs/results/$1-best
  if finished "$name"; then log "$name: finished ($out/RUN.md); skipped"; return 0; fi
  if ! finished "$1-matched" || [[ ! -d $from ]]; then
    log "$name: needs $1-matched finished, with its checkpoints in $from; skipped"
    return 0
  fi
  local cmd=(scripts/rejudge.py "$from" --judge-against best --out "runs/results/$name")
  log "$name: python ${cmd[*]}"
  rm -rf "runs/results/$name"  # an interrupted replay is made again (it trains nothing)
  local start; start=$(date +%s)
  $PY "${cmd[@]}" > "runs/results/$name.out" 2>> "runs/results/$name.log"
  local rc=$? wall=$(( $(date +%s) - start ))
  rm -rf "$out" && mkdir -p "$out"
  $PY -m ctxtree report "runs/results/$name" --out "$out" > /dev/null
  {
    echo "# $name: how this report was made"
    echo
    echo '```bash'
    echo "python ${cmd[*]}"
    echo "python -m ctxtree report runs/results/$name --out $out"
    echo '```'
    echo
    echo "exit status $rc; wall time $((wall / 60)) min $((wall % 60)) s to judge again and evaluate, no training (the trees, their continuations and the baselines are $1-matched's: docs/results/$1-matched/RUN.md), on $(getconf _NPROCESSORS_ONLN) CPUs (machine shared with other work), $(date -u +%F)"
    echo
    echo "Each split, judged in the run and now:"
    echo
    sed 's/^/    /' "runs/results/$name.out"
  } > "$out/RUN.md"
  save_tables "$name"
  log "$name: exit $rc, $wall s"
  return $rc
}

# run_unless_finished NAME ARGS...: run_and_report, or say where the finished report is
run_unless_finished() {
  if finished "$1"; then
    log "$1: finished (docs/results/$1/RUN.md); skipped"
    return 0
  fi
  run_and_report "$@"
}

budget_of() {  # budget_of FAMILY -> env steps per full-data policy (runs the pilot once)
  local family=$1 file=docs/results/budgets/$1
  if [[ ! -s $file ]]; then
    local job=${PILOT_JOB[$family]}
    run_and_report "pilot-$family" "jobs/$job.yaml" \
      --set "experiment.methods=[base]" --set "experiment.seeds=$SEEDS" \
      --set "training.env_steps=${PILOT_STEPS[$family]}" --set experiment.held_out=false \
      --set experiment.episodes=100 --set experiment.n_mc=20 >&2 || return 1
    $PY scripts/converged_budget.py "runs/results/pilot-$family" > "$file" || return 1
  fi
  cat "$file"
}

for job in "${@:-${ORDER[@]}}"; do
  family=${FAMILY[$job]}
  steps=$(budget_of "$family") || { log "$job: pilot failed"; continue; }
  log "$job: converged budget $steps env steps per full-data policy (pilot-$family)"
  budget=(--set "training.env_steps=$steps" --set tree.budget=proportional
          --set "tree.min_node_steps=$((steps / 4))")
  for kv in ${EXTRA[$job]:-}; do budget+=(--set "$kv"); done
  args=(--set "experiment.seeds=$SEEDS" "${budget[@]}")
  run_unless_finished "$job" "jobs/$job.yaml" "${args[@]}" "${PAPER_TREE[@]}"
  if [[ -z ${SKIP_NOPRUNE:-} && " ${NOPRUNE[*]} " == *" $job "* ]]; then
    run_unless_finished "$job-noprune" "jobs/$job.yaml" "${args[@]}" --set tree.prune=false "${PAPER_CHILDREN[@]}"
  fi
  if [[ -n ${EARNED:-} ]]; then
    run_unless_finished "$job-earned" "jobs/$job.yaml" "${args[@]}" "${EARNED_TREE[@]}" \
      "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${POOLED:-} ]]; then
    run_unless_finished "$job-pooled" "jobs/$job.yaml" "${args[@]}" "${POOLED_TREE[@]}" \
      "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${SPREAD:-} ]]; then
    run_unless_finished "$job-spread" "jobs/$job.yaml" "${args[@]}" "${SPREAD_TREE[@]}" \
      "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${LATE:-} ]]; then
    run_unless_finished "$job-late" "jobs/$job.yaml" "${args[@]}" "${LATE_TREE[@]}" \
      "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${MATCHED:-} ]]; then
    run_unless_finished "$job-matched" "jobs/$job.yaml" "${args[@]}" "${MATCHED_TREE[@]}" \
      "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${BEST:-} ]]; then rejudge_and_report "$job"; fi
  if [[ -n ${FRESH:-} ]]; then
    run_unless_finished "$job-fresh" "jobs/$job.yaml" --set "experiment.seeds=$FRESH_SEEDS" \
      "${budget[@]}" "${BEST_TREE[@]}" "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${PAPER_FRESH:-} ]]; then
    run_unless_finished "$job-paper-fresh" "jobs/$job.yaml" --set "experiment.seeds=$FRESH_SEEDS" \
      "${budget[@]}" "${PAPER_TREE[@]}" "${EARNED_METHODS[@]}"
  fi
  if [[ -n ${PROBE_FRESH:-} ]]; then
    run_unless_finished "$job-probe-fresh" "jobs/$job.yaml" --set "experiment.seeds=$FRESH_SEEDS" \
      "${budget[@]}" "${PROBE_TREE[@]}" "${EARNED_METHODS[@]}"
  fi
done
$PY scripts/results_index.py docs/results
