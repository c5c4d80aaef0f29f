#!/usr/bin/env bash
# The pipeline smoke test: the whole experiment DAG (pipelines/) on the tiny
# synthetic dataset, in a scratch work tree, then its incremental behaviour:
#  1. `make ablation` (parallel, -j2) runs every stage and writes the tables;
#  2. a second run has nothing to do (`make -q` succeeds);
#  3. changing a localization option reruns localization, evaluation and the
#     report, and nothing upstream;
#  4. every result carries a sidecar with the tool version, options and input hashes.
# Usage: smoke.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$(cd "$1" && pwd)
src=$(cd "$2" && pwd)
# Run as a fresh make, not as part of whatever make started the tests.
unset MAKEFLAGS MFLAGS MAKELEVEL MAKEOVERRIDES
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

mk() {
  make --no-print-directory -C "$src" BUILD_DIR="$build" DATASET=synth_tiny WORK_ROOT="$scratch/work" \
    DATA="$scratch/data" THREADS=2 "$@"
}
fail() { echo "pipeline smoke: FAILED: $*" >&2; exit 1; }

echo "== 1. the whole grid"
mk -j2 ablation > "$scratch/run1.log" 2>&1 || { tail -40 "$scratch/run1.log"; fail "make ablation"; }
for table in synth_tiny_table2 synth_tiny_table4; do
  [ -s "$scratch/work/report/$table.md" ] || fail "$table.md missing"
  [ -s "$scratch/work/report/$table.csv" ] || fail "$table.csv missing"
  cat "$scratch/work/report/$table.md"
done
# Real photos lifted with the ground-truth depth localize the tiny queries:
# at least half of them within the coarsest threshold (5 m, 10 deg).
awk -F, '$1 == "gt" && $2 == "photo" && $3 == "day" { found = 1; if ($7 + 0 < 50) bad = 1 }
         END { exit (found && !bad) ? 0 : 1 }' "$scratch/work/report/synth_tiny_table4.csv" ||
  fail "gt/photo day recall at (5 m, 10 deg) below 50 % (synth_tiny_table4.csv)"

echo "== 2. nothing to do on a second run"
mk -q ablation || { mk -n ablation | head -20; fail "a second make would run something"; }

echo "== 3. a localization option reruns only localization and what depends on it"
changed=$(mk -n ablation LOCALIZE_OPTIONS="--top_k 5 --max_error_px 10 --pa_half_extent 1 --pa_step 0.25 --seed 0")
echo "$changed" | grep -q "ml-localize" || fail "changing LOCALIZE_OPTIONS does not rerun ml-localize"
echo "$changed" | grep -q "ml-report" || fail "changing LOCALIZE_OPTIONS does not rerun ml-report"
if echo "$changed" | grep -qE "ml-(synth|poisson|simplify|ao|render|features|retrieve|match) "; then
  echo "$changed" | grep -E "ml-(synth|poisson|simplify|ao|render|features|retrieve|match) " | head
  fail "changing LOCALIZE_OPTIONS reruns an upstream stage"
fi
# Back to the original options: localization reruns once, then all is done.
mk -j2 ablation > "$scratch/run2.log" 2>&1 || { tail -40 "$scratch/run2.log"; fail "rerun"; }
mk -q ablation || fail "not up to date after the rerun"

echo "== 4. provenance sidecars"
for result in "$scratch"/work/synth_tiny/results/*.txt; do
  sidecar="$result.options.json"
  [ -s "$sidecar" ] || fail "no sidecar for $result"
  grep -q '"version"' "$sidecar" || fail "$sidecar lacks the tool version"
  grep -q '"hash"' "$sidecar" || fail "$sidecar lacks input hashes"
done
echo "pipeline smoke: ok"
