#!/usr/bin/env bash
# Reproduce the QP solver comparison of docs/benchmarks.md on a fresh machine:
#   benches/qp_compare/run.sh            (from anywhere; pin like a rig computer with taskset -c 1)
# 1. a local virtual environment benches/qp_compare/.venv with the pinned requirements (each
#    package on its own: one that cannot be installed is reported by compare.py as such);
# 2. the release `washout` binary;
# 3. QPs exported by the MPC every EVERY ticks of four library scenarios into
#    target/qp_compare/qps/<scenario>/;
# 4. compare.py: writes benches/qp_compare/results/{table.md,results.json,times.png}.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"
EVERY="${EVERY:-20}"
REPEAT="${REPEAT:-3}"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --upgrade pip
fi
grep -v '^\s*#' "$here/requirements.txt" | grep -v '^\s*$' | while read -r pkg; do
    "$venv/bin/pip" install -q "$pkg" || echo "run.sh: cannot install $pkg (compare.py reports it)" >&2
done
# WASHOUT_BIN=path uses an already built binary instead of building one.
if [ -n "${WASHOUT_BIN:-}" ]; then
    bin="$WASHOUT_BIN"
else
    cargo build --release --bin washout
    bin="${CARGO_TARGET_DIR:-$root/target}/release/washout"
fi
qps="${CARGO_TARGET_DIR:-$root/target}/qp_compare/qps"
rm -rf "$qps"
for s in double-lane-change-80 braking-60 slalom offroad-heave; do
    "$bin" run --mode mpc --scenario "problems/scenarios/$s.toml" --no-plots \
        --out "${CARGO_TARGET_DIR:-$root/target}/qp_compare/run-$s" \
        --export-qp "$qps/$s" --export-every "$EVERY" >/dev/null
done
echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc --all) cores, $(nproc) usable here; load: $(uptime | sed 's/.*load average/load average/')"
"$venv/bin/python" "$here/compare.py" --qp-dir "$qps" --washout "$bin" --repeat "$REPEAT" \
    --out "$here/results" "$@"
