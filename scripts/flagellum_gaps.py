#!/usr/bin/env python3
"""How close network nodes come to the flagellum, from a run's VTU snapshots (issue 25, item 6:
measured and reported, nothing changed). For each snapshot: the smallest distance from a free
network node to the flagellum's surface (its quadratic triangles taken by their corner nodes,
so within the chord error of the tube, ~0.003 μm), the node, and how many nodes are within
ε_N = 0.0796 μm. Usage: scripts/flagellum_gaps.py RUN_DIR [EPS_N]. Pure Python (no numpy)."""
import math, os, re, sys

def arrays(path):
    text = open(path).read()
    out = {}
    for m in re.finditer(r'<DataArray([^>]*)>(.*?)</DataArray>', text, re.S):
        name = re.search(r'Name="([^"]+)"', m.group(1))
        key = name.group(1) if name else 'points'
        out[key] = m.group(2).split()
    return out

def tri_dist(p, a, b, c):
    # distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5)
    sub = lambda u, v: (u[0]-v[0], u[1]-v[1], u[2]-v[2])
    dot = lambda u, v: u[0]*v[0]+u[1]*v[1]+u[2]*v[2]
    ab, ac, ap = sub(b, a), sub(c, a), sub(p, a)
    d1, d2 = dot(ab, ap), dot(ac, ap)
    if d1 <= 0 and d2 <= 0: return math.dist(p, a)
    bp = sub(p, b); d3, d4 = dot(ab, bp), dot(ac, bp)
    if d3 >= 0 and d4 <= d3: return math.dist(p, b)
    vc = d1*d4 - d3*d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        v = d1/(d1-d3); return math.dist(p, (a[0]+v*ab[0], a[1]+v*ab[1], a[2]+v*ab[2]))
    cp = sub(p, c); d5, d6 = dot(ab, cp), dot(ac, cp)
    if d6 >= 0 and d5 <= d6: return math.dist(p, c)
    vb = d5*d2 - d1*d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        w = d2/(d2-d6); return math.dist(p, (a[0]+w*ac[0], a[1]+w*ac[1], a[2]+w*ac[2]))
    va = d3*d6 - d5*d4
    if va <= 0 and (d4-d3) >= 0 and (d5-d6) >= 0:
        w = (d4-d3)/((d4-d3)+(d5-d6)); bc = sub(c, b)
        return math.dist(p, (b[0]+w*bc[0], b[1]+w*bc[1], b[2]+w*bc[2]))
    den = 1/(va+vb+vc); v, w = vb*den, vc*den
    q = (a[0]+ab[0]*v+ac[0]*w, a[1]+ab[1]*v+ac[1]*w, a[2]+ab[2]*v+ac[2]*w)
    return math.dist(p, q)

def main():
    run = sys.argv[1]
    eps = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0796
    vtk = os.path.join(run, 'vtk')
    ids = sorted(f[len('swimmer_'):-4] for f in os.listdir(vtk) if f.startswith('swimmer_'))
    times = {}
    pvd = open(os.path.join(run, 'swimmer.pvd')).read()
    for m in re.finditer(r'timestep="([^"]+)"[^>]*file="vtk/swimmer_(\d+)\.vtu"', pvd):
        times[m.group(2)] = float(m.group(1))
    print('t_s,min_gap_um,node,nodes_within_eps')
    overall = (math.inf, None, None)
    for i in ids:
        s = arrays(os.path.join(vtk, f'swimmer_{i}.vtu'))
        n = arrays(os.path.join(vtk, f'network_{i}.vtu'))
        pts = [tuple(map(float, s['points'][3*k:3*k+3])) for k in range(len(s['points'])//3)]
        conn = list(map(int, s['connectivity'])); offs = list(map(int, s['offsets']))
        part = list(map(float, s['part']))
        tris, start = [], 0
        for e, end in enumerate(offs):
            if part[e] == 1.0:
                c = conn[start:end]; tris.append((pts[c[0]], pts[c[1]], pts[c[2]]))
            start = end
        lo = [min(t[k][d] for t in tris for k in range(3)) - 0.3 for d in range(3)]
        hi = [max(t[k][d] for t in tris for k in range(3)) + 0.3 for d in range(3)]
        nodes = [tuple(map(float, n['points'][3*k:3*k+3])) for k in range(len(n['points'])//3)]
        best, within = (math.inf, None), 0
        for k, p in enumerate(nodes):
            if not all(lo[d] <= p[d] <= hi[d] for d in range(3)):
                continue
            d = min(tri_dist(p, *t) for t in tris)
            within += d < eps
            if d < best[0]: best = (d, k)
        t = times.get(i, float('nan'))
        print(f'{t:.4f},{best[0]:.5f},{best[1]},{within}')
        if best[0] < overall[0]: overall = (best[0], best[1], t)
    print(f'# smallest: {overall[0]:.5f} μm (node {overall[1]}, t = {overall[2]} s), ε_N = {eps}', file=sys.stderr)

main()
