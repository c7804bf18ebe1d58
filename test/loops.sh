#!/bin/bash
# Issue 31's proof: each test FILE given, 10 times in a row (its `timing` tests left out),
# in this checkout; one line per run appended to $LOOPS_DIR/results.tsv (commit, file, run,
# exit code, wall s, 1-min load, pytest's last line) and each run's output kept beside it.
# Start the load apart, e.g. `make test` again and again in a fresh clone.
#   bash test/loops.sh test/test_launch.py test/test_recorder.py
# Touch $LOOPS_DIR/STOP to end after the current run. LOOPS_N runs per file (10), numbered
# from LOOPS_FROM (1): e.g. LOOPS_N=2 LOOPS_FROM=9 for a loop's last two runs.
set -u
cd "$(dirname "$0")/.."
dir=${LOOPS_DIR:-/tmp/loops}
mkdir -p "$dir"
commit=$(git rev-parse --short HEAD)
for f in "$@"; do
  for i in $(seq "${LOOPS_FROM:-1}" $(( ${LOOPS_FROM:-1} + ${LOOPS_N:-10} - 1 ))); do
    [ -e "$dir/STOP" ] && exit 0
    log="$dir/$(basename "$f" .py)-$i.log"
    start=$(date +%s)
    tmp="$dir/tmp-$(basename "$f" .py)-$i"  # kept when the run fails (the nodes' logs)
    .venv/bin/python -m pytest -q -p no:cacheprovider -m "not timing" --basetemp="$tmp" "$f" \
      > "$log" 2>&1
    rc=$?
    [ "$rc" = 0 ] && rm -rf "$tmp"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$commit" "$f" "$i" "$rc" "$(( $(date +%s) - start ))" \
      "$(cut -d' ' -f1 /proc/loadavg)" "$(tail -1 "$log")" >> "$dir/results.tsv"
  done
done
