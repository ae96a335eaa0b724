#!/usr/bin/env bash
# Run a sweep on a Dask cluster started outside fieldseek: one scheduler and N single-threaded
# workers on loopback, torn down on exit (also on Ctrl-C or error).
#
# Usage:  benchmarks/dask_external_cluster.sh [SWEEP.toml] [OUT_DIR] [WORKERS]
#   SWEEP.toml  default (or ""): a small example sweep written to a temporary folder
#   OUT_DIR     default: runs/dask-external
#   WORKERS     default: 2
# Environment: VENV (default .venv) holding fieldseek and dask[distributed].
#
# On a real cluster, start `dask scheduler` on one host and `dask worker tcp://HOST:PORT` on the
# others (each able to import fieldseek and, with --save-results, to write OUT_DIR), then run
#   fieldseek sweep SWEEP.toml --out OUT_DIR --scheduler tcp://HOST:PORT
set -euo pipefail

VENV=${VENV:-.venv}
WORKERS=${3:-2}
OUT=${2:-runs/dask-external}
WORK=$(mktemp -d)
PIDS=()

cleanup() {
    for pid in "${PIDS[@]}"; do
        kill -TERM -- "-$pid" 2>/dev/null || true   # each was started in its own group
    done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
        kill -KILL -- "-$pid" 2>/dev/null || true
    done
    rm -rf "$WORK"
}
trap cleanup EXIT

if [[ -n "${1:-}" ]]; then
    SWEEP=$1
else
    SWEEP=$WORK/example.toml
    cat > "$SWEEP" <<'TOML'
name = "dask-external-example"
scenario = "paper"
seeds = 3
[overrides]
"run.steps" = 100
[axes]
"robots.count" = [3, 4]
"planner.strategy" = ["proposed", "lawnmower"]
TOML
fi

PORT=$("$VENV/bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
ADDRESS=tcp://127.0.0.1:$PORT

setsid "$VENV/bin/dask" scheduler --host 127.0.0.1 --port "$PORT" --no-dashboard \
    > "$WORK/scheduler.log" 2>&1 &
PIDS+=($!)
for _ in $(seq 150); do   # wait up to 30 s for the scheduler to listen
    if "$VENV/bin/python" -c "import socket, sys; sys.exit(socket.socket().connect_ex(('127.0.0.1', $PORT)))"; then
        break
    fi
    sleep 0.2
done

setsid "$VENV/bin/dask" worker "$ADDRESS" --nworkers "$WORKERS" --nthreads 1 --no-dashboard \
    > "$WORK/worker.log" 2>&1 &
PIDS+=($!)

echo "scheduler $ADDRESS with $WORKERS workers; sweep $SWEEP -> $OUT" >&2
time "$VENV/bin/fieldseek" sweep "$SWEEP" --out "$OUT" --scheduler "$ADDRESS"
