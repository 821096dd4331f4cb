#!/usr/bin/env bash
# What the host does to two busy vCPUs (docs/performance.md, "sixteenth session"): a
# floating-point loop and a pointer chase, each alone and two copies side by side, and the
# round trip of a cache line between two threads. Needs gcc.
# Usage: tools/host_probe.sh
set -euo pipefail
src="$(cd "$(dirname "$0")/host" && pwd)"
work=$(mktemp -d)
gcc -O2 -o "$work/fp_loop" "$src/fp_loop.c"
gcc -O2 -o "$work/chase" "$src/chase.c"
gcc -O2 -pthread -o "$work/pingpong" "$src/pingpong.c"
now() { date +%s.%N; }
pair() {
  local t0 t1 t2
  t0=$(now); "$@" >/dev/null; t1=$(now)
  "$@" >/dev/null & "$@" >/dev/null; wait; t2=$(now)
  python3 -c "import sys; a, b, c = map(float, sys.argv[1:]); print(f'alone {b - a:.2f} s, two side by side {c - b:.2f} s ({(c - b) / (b - a) - 1:+.0%})')" "$t0" "$t1" "$t2"
}
echo "floating point: $(pair "$work/fp_loop" 300000000 0.999 0.001)"
echo "pointer chase:  $(pair "$work/chase" 20000000)"
echo "cache line:     $("$work/pingpong")"
rm -rf "$work"
