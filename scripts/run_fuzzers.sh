#!/usr/bin/env bash
# Runs libFuzzer targets (`make fuzz`): run_fuzzers.sh BUILD_DIR SECONDS JOBS TARGET...
# Each target runs for SECONDS from its seeds in fuzz/corpus/<target>/ (read only), with the
# dictionary fuzz/<target>.dict (syntax, odd values, the format's keys); inputs with new
# coverage go to BUILD_DIR/fuzz_out/<target>/, the log to BUILD_DIR/fuzz_out/<target>.log and a
# failing input to BUILD_DIR/fuzz_out/<target>-crash-... (replay: BUILD_DIR/bin/fuzz_<target>
# FILE). JOBS targets run at a time. Exits 1 if any target found something (its log tail is
# printed).
# Environment: FUZZ_TIMEOUT (s per input, default 120), FUZZ_RSS_MB (default 2048).
set -uo pipefail
build=$1 seconds=$2 jobs=$3
shift 3
cd "$(dirname "$0")/.."
out=$build/fuzz_out
mkdir -p "$out/tmp"
export TMPDIR=$out/tmp  # the targets' input files
export ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

run() {
  local t=$1 dict=()
  mkdir -p "$out/$t"
  [ -f "fuzz/$t.dict" ] && dict=(-dict="fuzz/$t.dict")
  "$build/bin/fuzz_$t" "${dict[@]}" -max_total_time="$seconds" -timeout="${FUZZ_TIMEOUT:-120}" \
    -rss_limit_mb="${FUZZ_RSS_MB:-2048}" -print_final_stats=1 \
    -artifact_prefix="$out/$t-" "$out/$t" "fuzz/corpus/$t" \
    >"$out/$t.log" 2>&1
}

status=0
pids=() names=()
finish() {  # waits for the oldest running target
  local t=${names[0]}
  if wait "${pids[0]}"; then
    echo "fuzz: $t passed ($(grep -m1 -oE 'stat::number_of_executed_units: [0-9]+' "$out/$t.log" | grep -oE '[0-9]+$') runs)"
  else
    status=1
    echo "fuzz: $t FAILED, $out/$t.log ends:"
    tail -n 60 "$out/$t.log"
  fi
  pids=("${pids[@]:1}") names=("${names[@]:1}")
}
for t in "$@"; do
  [ "${#pids[@]}" -ge "$jobs" ] && finish
  echo "fuzz: $t for $seconds s"
  run "$t" &
  pids+=($!) names+=("$t")
done
while [ "${#pids[@]}" -gt 0 ]; do finish; done
exit $status
