#!/usr/bin/env bash
# Loop timing with the operator console under load (issue 13's acceptance): the same drive
# (simulated rig, MPC, the embedded lane change looped, SECONDS of driving, pinned to one CPU
# with taskset) run three times and its summary's timing line printed:
#   1. no --http;
#   2. --http, no client;
#   3. --http with three event-stream clients: two read (curl), one is stalled (connects with a
#      4 KB receive buffer, sends its request and never reads; python3).
# The drive's server threads share the pinned CPU with the loop (worst case).
#
# ROUNDS > 1 repeats the three, interleaved, so that a change of the machine's load spreads
# over all three.
#
#   tests/scripts/console_load.sh [BINARY] [SECONDS] [CPU] [ROUNDS]
# defaults: target/release/washout, 60, 1, 1.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${1:-target/release/washout} secs=${2:-60} cpu=${3:-1} rounds=${4:-1}
work=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"' EXIT
port=$((20000 + RANDOM % 20000))
drive() { # name, extra args...
  local name=$1; shift
  RUST_LOG=warn taskset -c "$cpu" "$bin" drive --rig sim --mode mpc --loop --duration-s "$secs" "$@" \
    > "$work/$name.out"
}
echo "uptime before: $(uptime)"
for round in $(seq "$rounds"); do
echo "round $round: $(uptime)"
drive none
drive idle --http "$port"
drive clients --http "$port" &
dpid=$!
for _ in $(seq 100); do curl -s -o /dev/null "http://127.0.0.1:$port/geometry" && break; sleep 0.1; done
for i in 1 2; do
  curl -s -N "http://127.0.0.1:$port/events" > "$work/reader$i.txt.$round" &
  pids+=($!)
done
python3 - "$port" <<'PY' &
import socket, sys, time
port = int(sys.argv[1])
s = socket.socket()
s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
s.connect(("127.0.0.1", port))
s.sendall(f"GET /events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
time.sleep(10_000)  # never reads
PY
pids+=($!)
wait "$dpid"
for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
pids=()
for name in none idle clients; do
  echo "== $name"
  grep -E '^(timing|cueing|console):' "$work/$name.out"
done
for i in 1 2; do
  echo "reader $i received $(grep -c '^data: ' "$work/reader$i.txt.$round") frames"
done
done
echo "uptime after:  $(uptime)"
