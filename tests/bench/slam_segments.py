#!/usr/bin/env python3
# Heading figures per 50 m segment from a `snomote-bench slam --diag FILE.csv` (branch slam8):
# the angle between the estimate's and the truth's displacement over each 50 m of true path
# (mean, sd, rms), the change of the yaw error over each segment (the wander), yaw RMS.
# Usage: python3 tests/bench/slam_segments.py run.csv [more.csv ...]
import csv, math, sys
def main(path, seg=50.0):
    rows = list(csv.DictReader(open(path)))
    t = [(float(r['tx']), float(r['ty'])) for r in rows]
    e = [(float(r['ex']), float(r['ey'])) for r in rows]
    dyaw = [float(r['dyaw']) for r in rows]
    est = [(a[0]+b[0], a[1]+b[1]) for a, b in zip(t, e)]
    dist = [0.0]
    for i in range(1, len(t)):
        dist.append(dist[-1] + math.hypot(t[i][0]-t[i-1][0], t[i][1]-t[i-1][1]))
    cuts = [0]
    for i, d in enumerate(dist):
        if d - dist[cuts[-1]] >= seg: cuts.append(i)
    hs, dy = [], []
    for a, b in zip(cuts, cuts[1:]):
        tv = (t[b][0]-t[a][0], t[b][1]-t[a][1]); ev = (est[b][0]-est[a][0], est[b][1]-est[a][1])
        h = math.degrees(math.atan2(tv[0]*ev[1]-tv[1]*ev[0], tv[0]*ev[0]+tv[1]*ev[1]))
        hs.append(h); dy.append(dyaw[b]-dyaw[a])
    n = len(hs)
    m = sum(hs)/n; sd = math.sqrt(sum((x-m)**2 for x in hs)/n)
    rmsh = math.sqrt(sum(x*x for x in hs)/n)
    rmsdy = math.sqrt(sum(x*x for x in dy)/n)
    yawrms = math.sqrt(sum(x*x for x in dyaw)/len(dyaw))
    fe = math.hypot(*e[-1])
    print(f"{path}: {dist[-1]:.0f} m, {n} segs; path heading err per {seg:.0f} m: mean {m:+.2f} sd {sd:.2f} rms {rmsh:.2f} deg; "
          f"yaw-err change per seg rms {rmsdy:.2f}; yaw rms {yawrms:.2f}; final horiz err {fe:.2f} m")
    print("  segs:", " ".join(f"{x:+.1f}" for x in hs))
for p in sys.argv[1:]: main(p)
