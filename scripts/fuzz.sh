#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang, ASan + UBSan, leak detection) and runs each in
# turn, one at a time, reporting crashes, leaks, timeouts and out-of-memory per target.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]    SECONDS per target (default 30); default every target
#   BUILD_DIR=dir   build folder (default build-fuzz in the repository)
#   JOBS=n          build parallelism (default: all cores)
#   SKIP_BUILD=1    use the targets already built in BUILD_DIR
#   KEEP_GOING=1    run each target its full time even after a failure (libFuzzer's -fork=1
#                   with -ignore_crashes/-ignore_timeouts/-ignore_ooms: one child process, so
#                   still one core), collecting every distinct failing input
#
# New interesting inputs go to $BUILD_DIR/fuzz/work/<target>/ (kept between runs, not committed);
# failing inputs to $BUILD_DIR/fuzz/artifacts/<target>-{crash,leak,timeout,oom}-<sha1>; logs to
# $BUILD_DIR/fuzz/logs/<target>.log. Exit status: 0 when every target ran clean, 1 otherwise.
# Reproduce a failure: $BUILD_DIR/fuzz/bin/fuzz_<target> <artifact>
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
seconds=${1:-30}
if [ $# -gt 0 ]; then shift; fi
build_dir=${BUILD_DIR:-$repo/build-fuzz}
jobs=${JOBS:-$(nproc)}

if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
  echo "fuzz.sh: SECONDS must be a positive integer, got '$seconds'" >&2
  exit 2
fi

if [ -z "${SKIP_BUILD:-}" ]; then
  # libFuzzer's runtime comes with Debian's libclang-rt-14-dev (scripts/setup.sh installs it).
  CC=${CC:-clang} CXX=${CXX:-clang++} cmake -S "$repo" -B "$build_dir" -G Ninja \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
    -DEGO3DPOSE_FUZZ=ON -DEGO3DPOSE_BUILD_TESTS=OFF >/dev/null
  cmake --build "$build_dir" -j "$jobs"
fi

manifest="$build_dir/fuzz/targets.txt"
if [ ! -f "$manifest" ]; then
  echo "fuzz.sh: $manifest missing: configure with -DEGO3DPOSE_FUZZ=ON first" >&2
  exit 2
fi

declare -A max_len
all_targets=()
while read -r name len; do
  [ -n "$name" ] || continue
  max_len[$name]=$len
  all_targets+=("$name")
done <"$manifest"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then targets=("${all_targets[@]}"); fi

artifacts="$build_dir/fuzz/artifacts"
logs="$build_dir/fuzz/logs"
mkdir -p "$artifacts" "$logs"

# Leaks fail a run; UB aborts it (the targets are built with -fno-sanitize-recover=all).
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

failed=0
start=$(date +%s)
printf '%-16s %8s %12s %10s %8s %8s %s\n' target seconds executions exec/s corpus peak_mb result
for name in "${targets[@]}"; do
  if [ -z "${max_len[$name]:-}" ]; then
    echo "fuzz.sh: unknown target '$name' (known: ${all_targets[*]})" >&2
    exit 2
  fi
  binary="$build_dir/fuzz/bin/fuzz_$name"
  work="$build_dir/fuzz/work/$name"
  mkdir -p "$work"
  rm -f "$artifacts/$name-"*
  log="$logs/$name.log"
  rc=0
  mode=()
  if [ -n "${KEEP_GOING:-}" ]; then
    mode=(-fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1)
  fi
  "$binary" "${mode[@]}" -max_total_time="$seconds" -max_len="${max_len[$name]}" -timeout=10 \
    -rss_limit_mb=2048 -malloc_limit_mb=2048 -detect_leaks=1 -print_final_stats=1 \
    -artifact_prefix="$artifacts/$name-" "$work" "$repo/fuzz/corpus/$name" >"$log" 2>&1 || rc=$?
  stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
  execs=$(stat number_of_executed_units)
  rate=$(stat average_exec_per_sec)
  peak=$(stat peak_rss_mb)
  if [ -z "$execs" ]; then
    # Fork mode prints no stat:: lines; its last status line is "#<execs>: ... exec/s <n> ...".
    last=$(grep -E '^#[0-9]+: .*exec/s' "$log" | tail -1 || true)
    execs=$(sed -n 's/^#\([0-9]*\):.*/\1/p' <<<"$last")
    rate=$(sed -n 's/.*exec\/s:\{0,1\} \([0-9]*\).*/\1/p' <<<"$last")
  fi
  corpus=$(find "$work" -type f | wc -l)
  found=$(find "$artifacts" -maxdepth 1 -name "$name-*" -type f ! -name "$name-slow-unit-*" | wc -l)
  result=ok
  if [ "$rc" -ne 0 ] || [ "$found" -gt 0 ]; then
    failed=1
    kinds=$(find "$artifacts" -maxdepth 1 -name "$name-*" -type f ! -name "$name-slow-unit-*" \
      -printf '%f\n' | sed "s/^$name-//; s/-.*//" | sort | uniq -c | awk '{printf "%s %s, ", $1, $2}')
    result="FAILED (exit $rc; ${kinds:-no artifact}see $log)"
  fi
  printf '%-16s %8s %12s %10s %8s %8s %s\n' "$name" "$seconds" "${execs:-?}" "${rate:-?}" \
    "$corpus" "${peak:-?}" "$result"
done
echo "fuzz.sh: ${#targets[@]} targets, $(( $(date +%s) - start )) s in all"
exit "$failed"
