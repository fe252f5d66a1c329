#!/usr/bin/env python3
"""Where network nodes press on the body, from a run's snapshots: for each network snapshot,
every node within K δ of the body's surface (or inside it), its gap in units of δ and its angle
from the swimmer's axis (0° the body's front, 180° the rear pole, where the flagellum starts),
the body's centre and axis taken from timeseries.csv at the snapshot's time. Output lines
`t_s node:gap@angle ...`. Usage: scripts/pressed_nodes.py RUN_DIR [K] [R_S_UM] [DELTA_UM]
(defaults 2, the paper's R_S = 0.6204 μm and δ = 0.1 R_S / ln 2000). Pure Python."""
import csv, math, os, re, sys


def arrays(path):
    text = open(path).read()
    out = {}
    for m in re.finditer(r'<DataArray([^>]*)>(.*?)</DataArray>', text, re.S):
        name = re.search(r'Name="([^"]+)"', m.group(1))
        out[name.group(1) if name else 'points'] = m.group(2).split()
    return out


def main():
    run = sys.argv[1]
    k_max = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    r_s = float(sys.argv[3]) if len(sys.argv) > 3 else 0.6204
    delta = float(sys.argv[4]) if len(sys.argv) > 4 else 0.1 * r_s / math.log(2000)
    rows = list(csv.DictReader(open(os.path.join(run, 'timeseries.csv'))))
    times = [float(r['t_s']) for r in rows]
    pvd = open(os.path.join(run, 'network.pvd')).read()
    for m in re.finditer(r'timestep="([^"]+)"[^>]*file="(vtk/network_\d+\.vtu)"', pvd):
        t = float(m.group(1))
        i = min(range(len(rows)), key=lambda j: abs(times[j] - t))
        if abs(times[i] - t) > 1e-6 * max(1.0, t):
            sys.exit(f'{run}: no timeseries row at the snapshot time {t} s')
        r = rows[i]
        c = [float(r[k]) for k in ('x_um', 'y_um', 'z_um')]
        w, x, y, z = (float(r[k]) for k in ('qw', 'qx', 'qy', 'qz'))
        # The swimmer's axis (its frame's x) in the lab frame.
        axis = [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)]
        pts = arrays(os.path.join(run, m.group(2)))['points']
        out = []
        for k in range(len(pts) // 3):
            d = [float(pts[3 * k + j]) - c[j] for j in range(3)]
            dist = math.sqrt(sum(v * v for v in d))
            gap = (dist - r_s) / delta
            if gap < k_max:
                cos = sum(d[j] * axis[j] for j in range(3)) / dist
                angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
                out.append(f'{k}:{gap:+.2f}@{angle:.0f}')
        print(f'{t:.4f}', ' '.join(out))


if __name__ == '__main__':
    main()
