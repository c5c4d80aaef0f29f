#!/usr/bin/env bash
# Runs every benchmark binary under <build>/bench and prints its table.
# Benchmarks measure; they assert nothing. Large inputs are generated into
# $TMPDIR (default /tmp) and removed afterwards.
set -euo pipefail
build_dir=${1:-build}
shopt -s nullglob
found=0
for bench in "$build_dir"/bench/*_bench; do
  [ -x "$bench" ] || continue
  found=1
  echo "== $(basename "$bench")"
  "$bench" --benchmark_counters_tabular=true
done
if [ "$found" -eq 0 ]; then
  echo "run_benchmarks: no benchmarks built in $build_dir/bench" >&2
  exit 1
fi
