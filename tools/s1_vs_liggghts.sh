#!/usr/bin/env bash
# Scenes S1 (cases/settle.dem, 20 000 steps), S1d (cases/settle_dense.dem, 2 000 steps) and S2
# (cases/scale.dem, 100 000 spheres, 2 000 steps) side by side with LIGGGHTS 3.8, alternated in
# one session: LIGGGHTS on 1 process, dem on 1 thread, LIGGGHTS on 2 processes (mpirun), dem on
# 2 threads, PASSES times (docs/performance.md quotes the ratios of each pass); at the end, the
# median ratio of each scene over the passes. Needs `liggghts`, `mpirun` and numpy (for gen_lattice.py):
#   apt-get install liggghts openmpi-bin; pip install numpy
# Usage: tools/s1_vs_liggghts.sh [PASSES] [SCENES]   (SCENES: "s1 s1d", the default, or any of
# s1, s1d, s2)
# Environment: DEM (the dem binary; default target/release/dem), REF (the LIGGGHTS inputs;
# default ../shared/reference/liggghts), WORK (scratch folder; default a new temporary one).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
passes=${1:-2}
scenes=${2:-"s1 s1d"}
dem=${DEM:-$root/target/release/dem}
ref=${REF:-$root/../shared/reference/liggghts}
work=${WORK:-$(mktemp -d)}
cd "$work"
rm -f ratios.txt
cp "$ref"/in.settle.liggghts "$ref"/gen_lattice.py .
[ -f s1_init.data ] || python3 -c "import gen_lattice as g; g.make('s1_init', 20000, 0.06, 0.06, 0.3)" >/dev/null
[ -f s1d_init.data ] || gunzip -c "$ref"/s1d_init.data.gz > s1d_init.data
case " $scenes " in *" s2 "*)
  [ -f s2_init.data ] || python3 -c "import gen_lattice as g; g.make('s2_init', 100000, 0.13, 0.13, 0.3)" >/dev/null ;;
esac
summary() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(round(d['wall_time_s'],3), d['kinetic_energy_final_j'], d['contacts_final'])" "$1"; }
rss() { grep "Maximum resident" "$1" | awk '{print $6}'; }
lig() { grep "Loop time" "$1" | awk '{print $4}'; }
for p in $(seq "$passes"); do
  for scene in $scenes; do
    case $scene in
      s1) data=s1_init.data; steps=20000; case_file=settle; width=0.06 ;;
      s1d) data=s1d_init.data; steps=2000; case_file=settle_dense; width=0.06 ;;
      s2) data=s2_init.data; steps=2000; case_file=scale; width=0.13 ;;
      *) echo "unknown scene $scene" >&2; exit 2 ;;
    esac
    args=(-in in.settle.liggghts -var datafile $data -var Lx $width -var Ly $width -var Lz 0.3 -var nsteps $steps)
    /usr/bin/time -v liggghts "${args[@]}" -var px 1 -log l1.log >/dev/null 2>t_l1.txt
    rm -rf d1; /usr/bin/time -v "$dem" run "$root/cases/$case_file.dem" --threads 1 --out d1 >/dev/null 2>t_d1.txt
    mpirun --allow-run-as-root --oversubscribe -np 2 liggghts "${args[@]}" -var px 2 -log l2.log >/dev/null 2>&1
    rm -rf d2; /usr/bin/time -v "$dem" run "$root/cases/$case_file.dem" --threads 2 --out d2 >/dev/null 2>t_d2.txt
    read -r d1s ke1 c1 <<<"$(summary d1/summary.json)"
    read -r d2s ke2 c2 <<<"$(summary d2/summary.json)"
    l1s=$(lig l1.log); l2s=$(lig l2.log)
    echo "pass $p $scene: LIGGGHTS np1 ${l1s} s (peak RSS $(rss t_l1.txt) kB), dem t1 ${d1s} s (peak RSS $(rss t_d1.txt) kB)," \
         "LIGGGHTS np2 ${l2s} s, dem t2 ${d2s} s (peak RSS $(rss t_d2.txt) kB);" \
         "dem/LIGGGHTS $(python3 -c "print(round($l1s/$d1s,2))")x on 1 core, $(python3 -c "print(round($l2s/$d2s,2))")x on 2;" \
         "dem final KE $ke1 / $ke2 J, $c1 / $c2 contacts"
    # Each pass's ratios, for the medians at the end.
    echo "$scene $(python3 -c "print($l1s/$d1s, $l2s/$d2s)")" >> ratios.txt
  done
done
# The median ratio of each scene over the passes (this host's drift moves single passes by
# ±15 %; the median of several is the figure to quote).
python3 - <<'PY'
import statistics
rows = {}
for line in open("ratios.txt"):
    scene, r1, r2 = line.split()
    rows.setdefault(scene, []).append((float(r1), float(r2)))
for scene, rs in rows.items():
    m1 = statistics.median(r[0] for r in rs)
    m2 = statistics.median(r[1] for r in rs)
    print(f"median over {len(rs)} passes, {scene}: dem/LIGGGHTS {m1:.2f}x on 1 core, {m2:.2f}x on 2")
PY
