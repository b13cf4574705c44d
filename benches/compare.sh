#!/usr/bin/env bash
# Old vs new binary in one run: every bundled scenario, without and with a recording,
# the two binaries alternating so that both see the same machine load. Prints each
# run's real-time factor (simulated time over the process's wall time) and the median
# speed-up.
#
#   benches/compare.sh OLD_VINEBENCH NEW_VINEBENCH [SEED...]
#
# Build the old binary from an earlier commit (e.g. `git worktree add /tmp/old REV`
# and `cargo build` there), the new one with `cargo build`.
set -euo pipefail
old=${1:?usage: compare.sh OLD NEW [SEED...]}
new=${2:?usage: compare.sh OLD NEW [SEED...]}
shift 2
seeds=("${@:-1}")
here=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

rtf() { # BIN SCENARIO SEED [extra args]: simulated time over the process's wall time
  # (start-up and writing the recording included, for both binaries alike)
  local bin=$1 scenario=$2 seed=$3
  shift 3
  local start end
  start=$(date +%s.%N)
  "$bin" run "$scenario" --seed "$seed" "$@" 2>/dev/null > "$tmp/summary.txt" || true
  end=$(date +%s.%N)
  awk -v wall="$(echo "$end - $start" | bc -l)" '/simulated time/ { printf "%.1f", $3 / wall }' "$tmp/summary.txt"
}

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-16s %5s %6s %10s %10s %8s\n' scenario seed rrd old new speed-up
ratios=()
for scenario in "$here"/scenarios/*.toml; do
  name=$(basename "$scenario" .toml)
  for seed in "${seeds[@]}"; do
    for rec in no yes; do
      extra=()
      [ "$rec" = yes ] && extra=(--rrd "$tmp/run.rrd")
      o=$(rtf "$old" "$scenario" "$seed" "${extra[@]}")
      n=$(rtf "$new" "$scenario" "$seed" "${extra[@]}")
      r=$(awk -v o="$o" -v n="$n" 'BEGIN { printf "%.2f", n / o }')
      ratios+=("$rec $r")
      printf '%-16s %5s %6s %9s× %9s× %7s×\n' "$name" "$seed" "$rec" "$o" "$n" "$r"
    done
  done
done
for rec in no yes; do
  printf '%s\n' "${ratios[@]}" | awk -v rec="$rec" '$1 == rec { print $2 }' | sort -n |
    awk -v rec="$rec" '{ v[NR] = $1 } END { m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2;
      printf "median speed-up, recording %s: %.2f× over %d runs\n", rec, m, NR }'
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
