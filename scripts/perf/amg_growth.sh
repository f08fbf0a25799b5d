#!/bin/bash
# mean CG iterations of the tank at 89k and 1.87e6 particles, 4 steps, BoomerAMG, with extra sets
B=/tmp/mps_tg
label=$1; shift
for sp in 0.0037977 0.00123266; do
  out=/work/runs/tankgrow/${label}_$sp
  nice -n 5 $B run /work/main/cases/hydrostatic_3d.toml --out $out --force --quiet --threads 1 --set time.max_steps=4 --set time.end=100 --set output.interval=0 --set particles.spacing=$sp --set 'pressure.preconditioner="boomeramg"' "$@" > $out.log 2>&1
  python3 -c "
import csv;r=list(csv.DictReader(open('$out/stats.csv')));c=[float(x['cg_iterations']) for x in r[1:]] or [float(x['cg_iterations']) for x in r];print('$label $sp', sum(c)/len(c), len(c))"
done
