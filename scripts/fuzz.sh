#!/usr/bin/env bash
# Fuzz the file loaders with libFuzzer (ASan + UBSan), each target for SECONDS.
#
#   scripts/fuzz.sh SECONDS [TARGET...]      TARGET: pcd ply obj xyz las config seeds
#                                            (default: all that are built)
#
# Configures (first time) and builds build-fuzz/ with clang, PCL_SUBSYM_FUZZ=ON, then
# runs the targets one after the other. Each fuzzes a working copy of its seed corpus
# (build-fuzz/fuzz-work/TARGET/corpus: what the repository's fuzz/corpus/TARGET holds
# plus what earlier runs found; the repository's corpus is never written), inputs of at
# most 64 KiB (loadCloud estimates normals: bigger clouds only slow it down). A crash,
# sanitizer report, undocumented exception, timeout (10 s), allocation over 1 GiB or
# RSS over 2 GiB is a finding: its input goes to build-fuzz/findings/TARGET/ and the
# target is restarted for the time left (at most 5 findings a target).
# Exits 1 when any target found something, 2 on a setup problem, 0 otherwise.
#
# Environment: JOBS (build jobs, default 2), FUZZ_BUILD_DIR (default build-fuzz),
# FUZZ_FRESH=1 (start from the repository's corpus again), FUZZ_ARGS (extra libFuzzer
# flags). Reproduce a finding: build-fuzz/fuzz/fuzz_TARGET ARTIFACT (add
# PCL_SUBSYM_FUZZ_VERBOSE=1 to see what each loader said).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD=${FUZZ_BUILD_DIR:-$ROOT/build-fuzz}
ALL_TARGETS=(pcd ply obj xyz las config seeds)

usage () {
  echo "usage: scripts/fuzz.sh SECONDS [TARGET...]   (TARGET: ${ALL_TARGETS[*]})" >&2
  exit 2
}
[ $# -ge 1 ] || usage
SECONDS_PER_TARGET=$1
shift
[[ "$SECONDS_PER_TARGET" =~ ^[1-9][0-9]*$ ]] || usage

# ---------------------------------------------------------------- toolchain
if ! command -v clang++ >/dev/null 2>&1 || ! command -v clang >/dev/null 2>&1; then
  echo "fuzz: clang/clang++ not found; install the Debian package 'clang' (apt-get install clang)" >&2
  exit 2
fi
RUNTIME_DIR=$(clang++ --print-runtime-dir 2>/dev/null || true)
FUZZER_LIB=$RUNTIME_DIR/libclang_rt.fuzzer-x86_64.a
if [ ! -f "$FUZZER_LIB" ]; then
  found=$(ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a 2>/dev/null | head -1 || true)
  echo "fuzz: the libFuzzer runtime (libclang_rt.fuzzer-x86_64.a) is not where clang++ looks" \
       "(${RUNTIME_DIR:-?}); install the Debian package 'libclang-rt-14-dev' (for clang 14;" \
       "libclang-rt-N-dev for clang N)${found:+; one exists at $found: use the clang++ it belongs to}" >&2
  exit 2
fi

# ---------------------------------------------------------------- build
if [ ! -f "$BUILD/CMakeCache.txt" ] || ! grep -q '^PCL_SUBSYM_FUZZ:BOOL=ON' "$BUILD/CMakeCache.txt"; then
  echo "fuzz: configuring $BUILD"
  cmake -S "$ROOT" -B "$BUILD" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang -DPCL_SUBSYM_FUZZ=ON \
        -DPCL_SUBSYM_BUILD_TESTS=OFF -DPCL_SUBSYM_BUILD_TOOLS=OFF -DPCL_SUBSYM_BUILD_BENCH=OFF \
        -DCMAKE_BUILD_TYPE=RelWithDebInfo >"$BUILD.configure.log" 2>&1 || {
    tail -20 "$BUILD.configure.log" >&2
    echo "fuzz: configuring failed (full log: $BUILD.configure.log)" >&2
    exit 2
  }
fi
echo "fuzz: building the harnesses (-j${JOBS:-2})"
start=$(date +%s)
if ! cmake --build "$BUILD" --target fuzzers -j "${JOBS:-2}" >"$BUILD/fuzz-build.log" 2>&1; then
  grep -E 'error|Error' "$BUILD/fuzz-build.log" | head -20 >&2
  echo "fuzz: the build failed (full log: $BUILD/fuzz-build.log)" >&2
  exit 2
fi
echo "fuzz: built in $(( $(date +%s) - start )) s"

# ---------------------------------------------------------------- targets
targets=()
if [ $# -eq 0 ]; then
  for t in "${ALL_TARGETS[@]}"; do
    [ -x "$BUILD/fuzz/fuzz_$t" ] && targets+=("$t")
  done
else
  for t in "$@"; do
    t=${t#fuzz_}
    if [ ! -x "$BUILD/fuzz/fuzz_$t" ]; then
      echo "fuzz: no target fuzz_$t in $BUILD/fuzz (fuzz_las needs src/io/las_io.cpp)" >&2
      exit 2
    fi
    targets+=("$t")
  done
fi

# One thread per run: the inputs are small, and a crash in a worker thread is harder to read.
export OMP_NUM_THREADS=1
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
MAX_FINDINGS=5

any_finding=0
summary=()
for t in "${targets[@]}"; do
  work=$BUILD/fuzz-work/$t
  findings=$BUILD/findings/$t
  [ "${FUZZ_FRESH:-0}" = 1 ] && rm -rf "$work"
  mkdir -p "$work/corpus" "$work/tmp" "$findings"
  cp -rn "$ROOT/fuzz/corpus/$t/." "$work/corpus/" 2>/dev/null || true
  dict=()
  [ -f "$ROOT/fuzz/$t.dict" ] && dict=(-dict="$ROOT/fuzz/$t.dict")

  echo "== fuzz_$t: ${SECONDS_PER_TARGET} s, corpus $(ls "$work/corpus" | wc -l) files"
  execs=0 spent=0 run=0 artifacts=()
  while [ $spent -lt "$SECONDS_PER_TARGET" ] && [ ${#artifacts[@]} -lt $MAX_FINDINGS ]; do
    run=$((run + 1))
    log=$work/run-$run.log
    left=$((SECONDS_PER_TARGET - spent))
    t0=$(date +%s)
    set +e
    # The harnesses' scratch files go to work/tmp, emptied after each run: a crashing
    # input leaves its file behind.
    # shellcheck disable=SC2086
    TMPDIR=$work/tmp "$BUILD/fuzz/fuzz_$t" "$work/corpus" -max_total_time="$left" -rss_limit_mb=2048 -timeout=10 \
      -malloc_limit_mb=1024 -max_len=65536 -print_final_stats=1 -artifact_prefix="$findings/" \
      "${dict[@]}" ${FUZZ_ARGS:-} >"$log" 2>&1
    rc=$?
    set -e
    rm -f "$work/tmp"/pcl_subsym_fuzz_*
    spent=$((spent + $(date +%s) - t0))
    n=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    [[ "$n" =~ ^[0-9]+$ ]] || n=0
    execs=$((execs + ${n:-0}))
    # The status lines: the corpus once loaded, and the last one before the end.
    { grep -E '^#[0-9]+[[:space:]]+INITED' "$log" || true; } | tail -1 | sed 's/^/   /'
    { grep -E '^#[0-9]+[[:space:]]+(NEW|REDUCE|pulse|DONE)' "$log" || true; } | tail -1 | sed 's/^/   /'
    artifact=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$log" | tail -1)
    if [ -n "$artifact" ]; then
      artifacts+=("$artifact")
      echo "   FINDING: $artifact"
      { grep -E '==FINDING==|Assertion|ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|SUMMARY:|ALARM:|out-of-memory|deadly signal' \
          "$log" || true; } | head -4 | cut -c1-300 | sed 's/^/     /'
      echo "     (log: $log)"
    elif [ $rc -ne 0 ]; then
      # Stopped without writing an input: report it rather than take it for a clean run.
      artifacts+=("(none written, exit $rc; see $log)")
      echo "   FINDING: fuzz_$t exited $rc without an artifact; last lines of $log:"
      tail -5 "$log" | sed 's/^/     /'
      break
    fi
    [ -z "$artifact" ] && break
  done
  rate=$(( spent > 0 ? execs / spent : execs ))
  if [ ${#artifacts[@]} -eq 0 ]; then
    result="no finding"
  else
    any_finding=1
    result="${#artifacts[@]} finding(s): ${artifacts[*]}"
  fi
  summary+=("$(printf '%-12s %10d execs %7d exec/s  %s' "fuzz_$t" "$execs" "$rate" "$result")")
done

echo
echo "== summary (${SECONDS_PER_TARGET} s per target)"
printf '%s\n' "${summary[@]}"
exit $any_finding
