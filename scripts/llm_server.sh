#!/usr/bin/env bash
# Start / stop / check a local OpenAI-compatible llama-cpp-python server (SmolLM2-135M by default).
#   scripts/llm_server.sh start [PORT] [extra server flags...]   -> prints the base URL when ready
#   scripts/llm_server.sh stop
#   scripts/llm_server.sh status
# State lives in ${SORT3D_LLM_SERVER_DIR:-/tmp/sort3d-llm-server} (pid file, log).
set -euo pipefail
DIR="${SORT3D_LLM_SERVER_DIR:-/tmp/sort3d-llm-server}"
PY="${PYTHON:-python}"
mkdir -p "$DIR"
cmd="${1:-status}"; shift || true
case "$cmd" in
  start)
    PORT="${1:-8765}"; shift || true
    if [ -f "$DIR/pid" ] && kill -0 "$(cat "$DIR/pid")" 2>/dev/null; then
      echo "already running (pid $(cat "$DIR/pid")): http://127.0.0.1:$(cat "$DIR/port")/v1"; exit 0
    fi
    setsid "$PY" -m sort3d.llm.llama_server --port "$PORT" "$@" >"$DIR/log" 2>&1 </dev/null &
    echo $! >"$DIR/pid"; echo "$PORT" >"$DIR/port"
    for _ in $(seq 1 120); do
      if curl -sf "http://127.0.0.1:$PORT/v1/models" >/dev/null 2>&1; then
        echo "http://127.0.0.1:$PORT/v1"; exit 0
      fi
      if ! kill -0 "$(cat "$DIR/pid")" 2>/dev/null; then echo "server exited; log:" >&2; tail -20 "$DIR/log" >&2; exit 1; fi
      sleep 0.5
    done
    echo "server did not answer within 60 s; log: $DIR/log" >&2; exit 1 ;;
  stop)
    if [ -f "$DIR/pid" ]; then
      PID="$(cat "$DIR/pid")"
      kill "$PID" 2>/dev/null || true
      for _ in $(seq 1 20); do kill -0 "$PID" 2>/dev/null || break; sleep 0.25; done
      kill -9 "$PID" 2>/dev/null || true
      rm -f "$DIR/pid"; echo "stopped"
    else echo "not running"; fi ;;
  status)
    if [ -f "$DIR/pid" ] && kill -0 "$(cat "$DIR/pid")" 2>/dev/null; then
      echo "running (pid $(cat "$DIR/pid")): http://127.0.0.1:$(cat "$DIR/port")/v1"
    else echo "not running"; exit 1; fi ;;
  *) echo "usage: $0 start [PORT] [flags] | stop | status" >&2; exit 2 ;;
esac
