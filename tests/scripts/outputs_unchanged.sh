#!/usr/bin/env bash
# Behaviour check for refactorings: run every library scenario in both modes with two `washout`
# binaries and compare `timeseries.csv` and `summary.json`, apart from the timing figures
# (`tick_us` column and key). The MPC runs with an unlimited wall-clock budget so that no
# fallback depends on the machine's load.
#
#   tests/scripts/outputs_unchanged.sh BEFORE_BINARY AFTER_BINARY [SCENARIO.toml ...]
#
# Build BEFORE from the old commit, e.g.
#   git worktree add /tmp/before <commit> && (cd /tmp/before && cargo build --release)
# and AFTER with `cargo build --release` here. Exit 0 when every output matches.
set -euo pipefail
before=$1 after=$2
shift 2
cd "$(dirname "$0")/../.."
scenarios=("$@")
[ ${#scenarios[@]} -gt 0 ] || scenarios=(problems/scenarios/*.toml)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
config=$work/deterministic.toml
sed 's/^\[mpc\]$/[mpc]\nbudget_ms = 1e9/' problems/configs/default.toml > "$config"
grep -q '^budget_ms = 1e9' "$config" || { echo "no [mpc] table in default.toml" >&2; exit 2; }
status=0
for s in "${scenarios[@]}"; do
  for mode in classical mpc; do
    name=$(basename "$s" .toml)-$mode
    for side in before after; do
      bin=$before; [ $side = after ] && bin=$after
      "$bin" run --scenario "$s" --mode $mode --config "$config" --no-plots \
        --out "$work/$side/$name" > /dev/null
    done
    if python3 - "$work/before/$name" "$work/after/$name" <<'PY'
import csv, json, sys
a, b = sys.argv[1], sys.argv[2]
def rows(d):
    with open(f"{d}/timeseries.csv") as f:
        r = list(csv.reader(f))
    i = r[0].index("tick_us")
    return [row[:i] + row[i + 1:] for row in r]
def summary(d):
    with open(f"{d}/summary.json") as f:
        s = json.load(f)
    s.pop("tick_us", None)
    return s
ok = rows(a) == rows(b) and summary(a) == summary(b)
sys.exit(0 if ok else 1)
PY
    then echo "same      $name"; else echo "DIFFERENT $name"; status=1; fi
  done
done
exit $status
