#!/usr/bin/env bash
# Per-stage wall and CPU times of the experiment DAG.
#
#   stage_time.sh run LOG TARGET COMMAND...
#       runs COMMAND (its exit status is this script's) and appends one line
#       "tool target wall_s cpu_s exit_status" to LOG. Lines are short, so
#       the appends of parallel jobs (make -jN) do not interleave.
#   stage_time.sh summary LOG
#       prints, per tool, the number of runs, the sum of wall times, the sum
#       of CPU times (user + system) and the longest run. Under make -jN the
#       wall times of parallel jobs overlap, so their sum exceeds the elapsed
#       time; the CPU sum is what the stage costs on any core count.
set -uo pipefail

case "${1:-}" in
  run)
    log=$2
    target=$3
    shift 3
    mkdir -p "$(dirname "$log")"
    start=$(date +%s.%N)
    "$@"
    status=$?
    end=$(date +%s.%N)
    # `times` prints the shell's and then its children's user and system
    # time as "XmY.YYYs"; the only child is COMMAND.
    # (`times` runs in this shell, not in a subshell that has no children.)
    times_file=$(mktemp)
    times > "$times_file"
    cpu=$(awk 'NR == 2 {
      t = 0
      for (i = 1; i <= 2; ++i) { split($i, p, "m"); sub("s", "", p[2]); t += p[1] * 60 + p[2] }
      printf "%.2f", t }' "$times_file")
    rm -f "$times_file"
    printf '%s %s %.2f %s %d\n' "$(basename "$1")" "$target" "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" "$cpu" "$status" >> "$log"
    exit "$status"
    ;;
  summary)
    log=$2
    if [ ! -s "$log" ]; then
      echo "stage times: nothing ran (no $log)"
      exit 0
    fi
    printf '%-12s %5s %10s %10s %10s  %s\n' stage runs wall_s cpu_s longest_s "longest target"
    awk '{ runs[$1]++; wall[$1] += $3; cpu[$1] += $4; if ($3 >= longest[$1]) { longest[$1] = $3; which[$1] = $2 }
           if ($5 != 0) failed[$1]++ }
         END {
           for (t in runs) printf "%-12s %5d %10.1f %10.1f %10.1f  %s%s\n", t, runs[t], wall[t], cpu[t], longest[t],
             which[t], (failed[t] ? "  (" failed[t] " failed)" : "")
         }' "$log" | sort
    awk '{ w += $3; c += $4 } END { printf "%-12s %5s %10.1f %10.1f\n", "all", "", w, c }' "$log"
    ;;
  *)
    echo "usage: stage_time.sh run LOG TARGET COMMAND... | stage_time.sh summary LOG" >&2
    exit 2
    ;;
esac
