#!/usr/bin/env bash
# A local multi-node Ray cluster on this machine: a head and one worker node, both bound to
# 127.0.0.1, with Ray's token authentication on. Used by the tests and for trying
# `ray job submit` without a real cluster.
#
#   deploy/local_cluster.sh start STATE_DIR [HEAD_CPUS] [WORKER_CPUS]
#   deploy/local_cluster.sh stop  STATE_DIR
#   deploy/local_cluster.sh stop-worker STATE_DIR     # kill the worker node only (fault drill)
#
# start writes STATE_DIR/env (source it: RAY_ADDRESS, RAY_AUTH_MODE, RAY_AUTH_TOKEN_PATH) and
# STATE_DIR/token (mode 600). stop kills only the processes of this cluster, found by its
# own temp dir, by pid: never `ray stop`, which would stop every Ray on the machine.
set -euo pipefail
cmd=${1:?usage: $0 start|stop|stop-worker STATE_DIR}
state=${2:?state dir}
mkdir -p "$state"
state=$(cd "$state" && pwd)
# Each node gets its own temp dir (sockets, logs, runtime-env files): two nodes sharing one
# would garbage-collect each other's job working directories. They live under a short path
# (Ray's unix sockets must fit in 107 bytes), recorded in STATE_DIR/ray_tmp.
if [ "$cmd" = start ]; then
  mktemp -d /tmp/ctxtree-ray.XXXXXX > "$state/ray_tmp"
fi
ray_tmp=$(cat "$state/ray_tmp" 2>/dev/null || echo "$state/none")
head_tmp="$ray_tmp/head"
worker_tmp="$ray_tmp/worker"
ports="$state/ports"

descendants() {  # the pids below $1 (workers, agents, job drivers rename their argv)
  local child
  for child in $(ps -o pid= --ppid "$1" 2>/dev/null); do
    echo "$child"
    descendants "$child"
  done
}

kill_matching() {  # kill, by pid, the Ray processes whose command line names $1, and theirs
  local roots pids pid
  roots=$(pgrep -f -- "$1" || true)
  pids=""
  for pid in $roots; do pids="$pids $pid $(descendants "$pid")"; done
  if [ -n "${pids// /}" ]; then kill -9 $pids 2>/dev/null || true; fi
}

free_port() {
  python3 -c 'import socket;s=socket.socket();s.bind(("127.0.0.1",0));print(s.getsockname()[1])'
}

case "$cmd" in
start)
  head_cpus=${3:-1}; worker_cpus=${4:-1}
  gcs_port=$(free_port)
  dash_port=$(free_port)
  umask 077
  python3 -c 'import secrets;print(secrets.token_hex(32))' > "$state/token"
  umask 022
  export RAY_AUTH_MODE=token RAY_AUTH_TOKEN_PATH="$state/token"
  export RAY_USAGE_STATS_ENABLED=0 OMP_NUM_THREADS=1
    # Two nodes on one host: every per-node port must differ (agents, metrics, runtime env).
  ray start --head --node-ip-address=127.0.0.1 --port="$gcs_port" --num-cpus="$head_cpus" \
    --dashboard-host=127.0.0.1 --dashboard-port="$dash_port" --include-dashboard=true \
    --dashboard-agent-listen-port="$(free_port)" --dashboard-agent-grpc-port="$(free_port)" \
    --metrics-export-port="$(free_port)" --runtime-env-agent-port="$(free_port)" \
    --temp-dir="$head_tmp" --disable-usage-stats >"$state/head.log" 2>&1
  ray start --address="127.0.0.1:$gcs_port" --node-ip-address=127.0.0.1 \
    --dashboard-agent-listen-port="$(free_port)" --dashboard-agent-grpc-port="$(free_port)" \
    --metrics-export-port="$(free_port)" --runtime-env-agent-port="$(free_port)" \
    --num-cpus="$worker_cpus" --temp-dir="$worker_tmp" --disable-usage-stats \
    --resources='{"ctxtree_worker_node": 1}' >"$state/worker.log" 2>&1
  echo "$gcs_port $dash_port" > "$ports"
  # Wait until the job server can place a job (its agents register a few seconds late).
  for _ in $(seq 1 60); do
    if RAY_AUTH_MODE=token RAY_AUTH_TOKEN_PATH="$state/token" \
       ray job list --address "http://127.0.0.1:$dash_port" >/dev/null 2>&1 &&
       [ "$(RAY_AUTH_MODE=token RAY_AUTH_TOKEN_PATH="$state/token" python3 -c "
import ray; ray.init(address='127.0.0.1:$gcs_port', log_to_driver=False)
print(sum(1 for n in ray.nodes() if n['Alive']))" 2>/dev/null | tail -1)" = "2" ]; then
      break
    fi
    sleep 1
  done
  cat > "$state/env" <<ENV
export RAY_ADDRESS=http://127.0.0.1:$dash_port
export RAY_GCS_ADDRESS=127.0.0.1:$gcs_port
export RAY_AUTH_MODE=token
export RAY_AUTH_TOKEN_PATH=$state/token
ENV
  echo "cluster up: dashboard/jobs http://127.0.0.1:$dash_port, GCS 127.0.0.1:$gcs_port"
  ;;
stop-worker)
  kill_matching "$worker_tmp"
  ;;
stop)
  kill_matching "$worker_tmp"
  kill_matching "$head_tmp"
  rm -f "$ports"
  case "$ray_tmp" in /tmp/ctxtree-ray.*) rm -rf "$ray_tmp" ;; esac
  ;;
*)
  echo "unknown command $cmd" >&2; exit 2 ;;
esac
