#!/usr/bin/env python3
"""Where a run's steps go, from its steps.csv (`run.step_log = true`): every trial step classed
by the state component that limited it (the largest weighted error): the swimmer (centre,
orientation, phase), a node pressed on the body (within 2 δ of the surface or inside), a node
approaching (2–12 δ), a node farther, or a rest length. Per class: the time its accepted steps
cover, their count, steps per motor rotation there, rejected trials. Usage:
scripts/steps_by_limit.py RUN_DIR [MOTOR_HZ] [DELTA_UM] (defaults: the Newtonian 71.639 Hz of
the paper's swimmer, δ = 0.00816 μm). Pure Python."""
import csv, sys

run = sys.argv[1]
motor = float(sys.argv[2]) if len(sys.argv) > 2 else 71.639
delta = float(sys.argv[3]) if len(sys.argv) > 3 else 0.00816
classes = ['swimmer', 'pressed (<= 2 δ)', 'approaching (2-12 δ)', 'node > 12 δ', 'rest length']
acc = {c: [0, 0.0] for c in classes}
rej = {c: 0 for c in classes}
for r in csv.DictReader(open(f'{run}/steps.csv')):
    dom = r['dominant']
    if dom.startswith('node'):
        gap = float(r['dominant_gap_um']) if r['dominant_gap_um'] else 1e9
        c = classes[1] if gap <= 2 * delta else classes[2] if gap <= 12 * delta else classes[3]
    elif dom.startswith('rest_length'):
        c = classes[4]
    else:
        c = classes[0]
    if r['outcome'] == 'accepted':
        acc[c][0] += 1
        acc[c][1] += float(r['h_s'])
    else:
        rej[c] += 1
total_t = sum(v[1] for v in acc.values())
print('| limited by | time s (share) | accepted | steps per rotation there | rejected (of its accepted) |')
print('|---|---|---|---|---|')
for c in classes:
    n, t = acc[c]
    if n == 0 and rej[c] == 0:
        continue
    per = n / (t * motor) if t > 0 else float('nan')
    print(f'| {c} | {t:.3f} ({100*t/total_t:.0f} %) | {n} | {per:.1f} | {rej[c]} ({100*rej[c]/max(n,1):.0f} %) |')
n = sum(v[0] for v in acc.values()); r = sum(rej.values())
print(f'| all | {total_t:.3f} | {n} | {n/(total_t*motor):.1f} | {r} ({100*r/n:.0f} %) |')
