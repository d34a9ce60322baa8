#!/usr/bin/env bash
# Start / stop / check a local OpenAI-compatible llama-cpp-python server (SmolLM2-135M by default).
#   scripts/llm_server.sh start [PORT] [extra server flags...]   -> prints the base URL when ready
#   scripts/llm_server.sh stop
#   scripts/llm_server.sh status
# The server binds 127.0.0.1. With --api_key KEY (or SORT3D_LLM_SERVER_KEY set) it requires that key;
# the readiness check sends it. State lives in ${SORT3D_LLM_SERVER_DIR:-/tmp/sort3d-llm-server}
# (pid, port, key-free log); a start that fails removes the pid file and stops the process.
set -euo pipefail
DIR="${SORT3D_LLM_SERVER_DIR:-/tmp/sort3d-llm-server}"
PY="${PYTHON:-python3}"
WAIT_S="${SORT3D_LLM_SERVER_WAIT:-120}"
mkdir -p "$DIR"
cmd="${1:-status}"; shift || true

running() { [ -f "$DIR/pid" ] && kill -0 "$(cat "$DIR/pid")" 2>/dev/null; }

stop_pid() {
  local pid="$1"
  kill "$pid" 2>/dev/null || true
  for _ in $(seq 1 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
  kill -9 "$pid" 2>/dev/null || true
}

case "$cmd" in
  start)
    PORT="${1:-8765}"; shift || true
    if running; then
      echo "already running (pid $(cat "$DIR/pid")): http://127.0.0.1:$(cat "$DIR/port")/v1"; exit 0
    fi
    rm -f "$DIR/pid"
    # the key for the readiness request: --api_key KEY / --api_key=KEY, else SORT3D_LLM_SERVER_KEY
    KEY="${SORT3D_LLM_SERVER_KEY:-}"
    args=("$@"); has_key=0
    for ((i = 0; i < ${#args[@]}; i++)); do
      case "${args[$i]}" in
        --api_key) KEY="${args[$((i + 1))]:-}"; has_key=1 ;;
        --api_key=*) KEY="${args[$i]#--api_key=}"; has_key=1 ;;
      esac
    done
    if [ -n "$KEY" ] && [ "$has_key" = 0 ]; then args+=(--api_key "$KEY"); fi
    setsid "$PY" -m sort3d.llm.llama_server --host 127.0.0.1 --port "$PORT" "${args[@]}" >"$DIR/log" 2>&1 </dev/null &
    PID=$!
    echo "$PID" >"$DIR/pid"; echo "$PORT" >"$DIR/port"
    auth=()
    if [ -n "$KEY" ]; then auth=(-H "Authorization: Bearer $KEY"); fi
    for _ in $(seq 1 $((WAIT_S * 2))); do
      code="$(curl -s -o /dev/null -w '%{http_code}' "${auth[@]}" "http://127.0.0.1:$PORT/v1/models" 2>/dev/null || true)"
      if [ "$code" = "200" ]; then echo "http://127.0.0.1:$PORT/v1"; exit 0; fi
      if [ "$code" = "401" ] || [ "$code" = "403" ]; then
        echo "server answers HTTP $code: it needs an API key; pass --api_key KEY or set SORT3D_LLM_SERVER_KEY" >&2
        stop_pid "$PID"; rm -f "$DIR/pid"; exit 1
      fi
      if ! kill -0 "$PID" 2>/dev/null; then
        echo "server exited; log:" >&2; tail -20 "$DIR/log" >&2; rm -f "$DIR/pid"; exit 1
      fi
      sleep 0.5
    done
    echo "server did not answer within $WAIT_S s; stopped it; log: $DIR/log" >&2
    stop_pid "$PID"; rm -f "$DIR/pid"; exit 1 ;;
  stop)
    if [ -f "$DIR/pid" ]; then
      stop_pid "$(cat "$DIR/pid")"
      rm -f "$DIR/pid"; echo "stopped"
    else echo "not running"; fi ;;
  status)
    if running; then
      echo "running (pid $(cat "$DIR/pid")): http://127.0.0.1:$(cat "$DIR/port")/v1"
    else rm -f "$DIR/pid"; echo "not running"; exit 1; fi ;;
  *) echo "usage: $0 start [PORT] [flags] | stop | status" >&2; exit 2 ;;
esac
