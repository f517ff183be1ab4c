#!/usr/bin/env bash
# Compile time and peak memory at the JMAG-RT real-time map sizes: the PM270L8 map resampled
# onto 33 x 32 x 65 and 65 x 65 x 128 (id x iq x theta nodes) by the independent plant's
# interpolant (`sim/examples/resample.rs`; generated here, never committed), then `pmsmc
# check`, `pmsmc compile --target c` and `--target rust` of each, timed by /usr/bin/time -v
# (wall seconds, max RSS). Prints a markdown table with the limits asked of each size and
# the table bytes; writes the maps and outputs to target/sizes/ (or $PMSMC_SIZES_OUT).
# Wall time depends on the machine and its load: the figures are for comparison on one
# machine, not assertions. Usage: scripts/sizes.sh [SIZE...] (default: 33x32x65 65x65x128).
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x /usr/bin/time ]; then
  echo "error: /usr/bin/time not found (Debian: apt-get install time)" >&2
  exit 1
fi
out=${PMSMC_SIZES_OUT:-target/sizes}
mkdir -p "$out"
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(33x32x65 65x65x128)

echo "== building pmsmc and the resampler (release)" >&2
CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-1} cargo build -q --release -p pmsmc-cli
CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-1} cargo build -q --release -p pmsmc-sim --example resample
pmsmc=target/release/pmsmc

# limit SIZE -> "seconds MiB" asked of each command at that size
limit() {
  case $1 in
    33x32x65) echo "10 1024" ;;
    65x65x128) echo "60 2048" ;;
    *) echo "- -" ;;
  esac
}

# measure NAME CMD...: runs CMD under /usr/bin/time -v; prints "seconds MiB"
measure() {
  local log=$1
  shift
  /usr/bin/time -v "$@" > "$log.out" 2> "$log.time"
  awk -F': ' '
    /Elapsed \(wall clock\)/ { n = split($2, t, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + t[i] }
    /Maximum resident set size/ { kb = $2 }
    END { printf "%.1f %.0f\n", s, kb / 1024 }' "$log.time"
}

echo "| size (id x iq x theta) | command | wall s | max RSS MiB | limit s / MiB | table bytes |"
echo "|---|---|---:|---:|---|---:|"
for size in "${sizes[@]}"; do
  IFS=x read -r n0 n1 n2 <<< "$size"
  dir="$out/$size"
  if [ ! -f "$dir/pmsmc.toml" ]; then
    echo "== resampling examples/pm270l8 onto $size" >&2
    target/release/examples/resample examples/pm270l8/pmsmc.toml "$n0" "$n1" "$n2" "$dir" >&2
  fi
  read -r ls lm <<< "$(limit "$size")"
  for cmd in check c rust; do
    echo "== $size: $cmd" >&2
    case $cmd in
      check) read -r s m <<< "$(measure "$dir/check" "$pmsmc" check "$dir/pmsmc.toml")"
             bytes=$(awk '/^  total/ { print $2 }' "$dir/check.out") ;;
      *) bytes="(same)"
         read -r s m <<< "$(measure "$dir/$cmd" "$pmsmc" compile --target "$cmd" --out "$dir/$cmd" "$dir/pmsmc.toml")" ;;
    esac
    label=$([ "$cmd" = check ] && echo "check" || echo "compile --target $cmd")
    echo "| $n0 x $n1 x $n2 | $label | $s | $m | $ls / $lm | ${bytes:-} |"
  done
done
