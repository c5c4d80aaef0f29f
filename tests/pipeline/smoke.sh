#!/usr/bin/env bash
# The pipeline smoke test: the whole experiment DAG (pipelines/) on the tiny
# synthetic dataset, in a scratch work tree, then its incremental behaviour:
#  1. `make ablation` (parallel, -j2) runs every stage and writes every
#     declared output: results, evaluations, tables 1-4 and their plots;
#  2. a second run has nothing to do (`make -q` succeeds);
#  3. changing a localization option reruns localization, evaluation and the
#     report, and nothing upstream;
#  4. every result carries a sidecar with the tool version, options and input hashes;
#  5. a -j1 run killed (SIGKILL to its process group) in the middle of the
#     render stage, then rerun, ends with exactly the files of the -j2 run,
#     byte for byte: so an interrupted stage resumes correctly and the
#     parallelism does not change any output. Files that hold wall times are
#     only checked to exist: timings.log, the tools' JSON reports
#     (meshes/*.json, renders/*/*/report.json, sfm/report.json) and Table 1
#     (ml-localize's logs are compared without their wall-time lines);
#     so are the sidecars (they hash those timed files).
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
report="$scratch/work/report/synth_tiny"
for table in table1 table2 table3 table4; do
  [ -s "${report}_$table.md" ] || fail "${report}_$table.md missing"
  [ -s "${report}_$table.csv" ] || fail "${report}_$table.csv missing"
  [ -s "${report}_$table.md.options.json" ] || fail "${report}_$table.md has no sidecar"
  cat "${report}_$table.md"
done
for plot in table2_curves table3_curves table3_size table4_curves; do
  head -c 8 "${report}_$plot.png" | od -An -c | grep -q 'P   N   G' || fail "${report}_$plot.png is not a PNG"
  [ -s "${report}_$plot.png.gp" ] || fail "${report}_$plot.png has no gnuplot script"
done
# (A results file may be empty: no query localized.)
for experiment in $(mk experiments); do
  [ -f "$scratch/work/synth_tiny/results/$experiment.txt" ] || fail "results/$experiment.txt missing"
  for f in results/$experiment.log.json eval/$experiment.json eval/$experiment.csv; do
    [ -s "$scratch/work/synth_tiny/$f" ] || fail "$f missing"
  done
done
# Table 1 has a row per (mesh, style) with positive counts and a render time.
awk -F, 'NR > 1 && ($4 + 0 <= 0 || $5 + 0 <= 0 || ($2 != "" && $7 == "")) { bad = 1 } NR > 1 { n++ }
         END { exit (n >= 8 && !bad) ? 0 : 1 }' "${report}_table1.csv" ||
  fail "Table 1 lacks rows, counts or render times (${report}_table1.csv)"
# Real photos lifted with the ground-truth depth localize the tiny queries:
# at least half of them within the coarsest threshold (5 m, 10 deg).
awk -F, '$1 == "gt" && $2 == "photo" && $3 == "day" { found = 1; if ($7 + 0 < 50) bad = 1 }
         END { exit (found && !bad) ? 0 : 1 }' "${report}_table4.csv" ||
  fail "gt/photo day recall at (5 m, 10 deg) below 50 % (${report}_table4.csv)"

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
echo "== 5. a -j1 run killed midway and rerun equals the -j2 run"
mv "$scratch/work" "$scratch/work.j2"
# Its own session, so that one kill reaches make and every tool it started.
setsid make --no-print-directory -C "$src" BUILD_DIR="$build" DATASET=synth_tiny WORK_ROOT="$scratch/work" \
  DATA="$scratch/data" THREADS=2 -j1 ablation > "$scratch/killed.log" 2>&1 &
pid=$!
# Kill while the first rendering folder is being filled (after its first product).
for _ in $(seq 3000); do
  [ -n "$(find "$scratch/work/synth_tiny/renders" \( -name '*.exr' -o -name '*.png' \) ! -name '.*' -print -quit \
    2> /dev/null)" ] && break
  kill -0 "$pid" 2> /dev/null || break
  sleep 0.1
done
kill -0 "$pid" 2> /dev/null || { tail -20 "$scratch/killed.log"; fail "the -j1 run ended before it could be killed"; }
kill -KILL -- "-$pid"
wait "$pid" 2> /dev/null || true  # (bash reports the job as Killed)
echo "killed after: $(grep -c 'stage_time.sh run' "$scratch/killed.log") commands started"
mk -j1 ablation > "$scratch/run3.log" 2>&1 || { tail -40 "$scratch/run3.log"; fail "rerun after the kill"; }
mk -q ablation || fail "not up to date after the rerun"
# Every output: same set of files (a killed tool's hidden temporary files are
# not outputs), same bytes except where wall times are recorded.
timed='^(synth_tiny/timings\.log|synth_tiny/meshes/[^/]*\.json|synth_tiny/meshes/[^/]*t\.ply\.options\.json|synth_tiny/renders/[^/]*/[^/]*/report\.json|synth_tiny/sfm/report\.json|report/synth_tiny_table1\.(md|csv|md\.options\.json))$'
list() { (cd "$1" && find . -type f ! -name '.*.tmp-*' | sed 's|^\./||' | LC_ALL=C sort); }
diff <(list "$scratch/work.j2") <(list "$scratch/work") > "$scratch/files.diff" ||
  { head -20 "$scratch/files.diff"; fail "the killed-and-rerun -j1 run has other files than the -j2 run"; }
# Sidecars hash their inputs, some of which hold wall times (the tools' JSON
# reports): they are checked to exist (step 4 checks their content). HDF5
# files are written without object times (libloc/feature_io.cc), so they
# are compared byte for byte like the rest.
sidecar='\.options\.json$'
# ml-localize's logs hold wall times (per query "*_s", per run "seconds",
# "queries_per_second"): compared without those lines.
untimed() { grep -vE '^ *"([a-z_]*_s|seconds|queries_per_second)": ' "$1"; }
compared=0
while read -r f; do
  if [[ "$f" =~ $timed || "$f" =~ $sidecar ]]; then continue; fi
  if [[ "$f" == */results/*.log.json ]]; then
    cmp -s <(untimed "$scratch/work.j2/$f") <(untimed "$scratch/work/$f") ||
      fail "$f differs (beyond its wall time) between the -j2 run and the killed-and-rerun -j1 run"
    compared=$((compared + 1))
    continue
  fi
  cmp -s "$scratch/work.j2/$f" "$scratch/work/$f" || fail "$f differs between the -j2 run and the killed-and-rerun -j1 run"
  compared=$((compared + 1))
done < <(list "$scratch/work")
leftovers=$(find "$scratch/work" -name '.*.tmp-*' | wc -l)
echo "$compared files identical; $(list "$scratch/work" | grep -cE "$timed") with wall times and" \
  "$(list "$scratch/work" | grep -cE "$sidecar") sidecars exist in both; $leftovers temporary files left by the kill"
echo "pipeline smoke: ok"
