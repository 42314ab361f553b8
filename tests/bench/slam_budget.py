#!/usr/bin/env python3
# Error budget from a `snomote-bench slam --diag FILE.csv` (branch slam9): the horizontal error
# split along / across the true track, its correlation with an exponential average of the fixes'
# own errors (what the map-frame filter passes through), the yaw-error change over each turn
# (|commanded yaw rate| > 2 deg/s, widened by 1 s each side) and its associations per frame, and
# the random walk of the map's own heading on the straights (the best particle's yaw error less
# its map-frame yaw, over windows of 10 / 20 / 40 s that keep 10 s clear of a turn), with the
# cross-track RMS that walk gives a constant-velocity Kalman filter of 4.1 m fixes at 1 Hz:
# sqrt(sqrt(2) (q R^3)^(1/4)), q = (v sigma)^2 (src/slam/README.md, branch slam9).
# Usage: python3 tests/bench/slam_budget.py run.csv [more.csv ...]
import csv, math, sys

def rms(xs):
    return math.sqrt(sum(x * x for x in xs) / max(1, len(xs)))

def ema(xs, tau, dt=0.5):
    out, s = [], 0.0
    for x in xs:
        s += dt / tau * (x - s)
        out.append(s)
    return out

def corr(a, b):
    n = len(a); ma = sum(a) / n; mb = sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    return sab / math.sqrt(sum((x - ma) ** 2 for x in a) * sum((y - mb) ** 2 for y in b) + 1e-12)

def main(path, speed=0.95, gps_sigma=4.1):
    rows = list(csv.DictReader(open(path)))
    col = lambda k: [float(r[k]) for r in rows]
    ex, ey, ez, yaw = col('ex'), col('ey'), col('ez'), [math.radians(v) for v in col('true_yaw')]
    gx, gy, w, dyaw, assoc, myaw = col('gps_ex'), col('gps_ey'), col('yaw_rate_dps'), col('dyaw'), col('assoc'), col('map_yaw_deg')
    along = [x * math.cos(h) + y * math.sin(h) for x, y, h in zip(ex, ey, yaw)]
    cross = [-x * math.sin(h) + y * math.cos(h) for x, y, h in zip(ex, ey, yaw)]
    galong = [x * math.cos(h) + y * math.sin(h) for x, y, h in zip(gx, gy, yaw)]
    gcross = [-x * math.sin(h) + y * math.cos(h) for x, y, h in zip(gx, gy, yaw)]
    print(f"{path}: RMS x {rms(ex):.2f} y {rms(ey):.2f} z {rms(ez):.2f} m, along {rms(along):.2f} cross {rms(cross):.2f} m")
    for tau in (10, 20):
        print(f"  corr. with a {tau} s average of the fixes' errors: along {corr(along, ema(galong, tau)):.2f}, "
              f"cross {corr(cross, ema(gcross, tau)):.2f}")
    turn = [abs(v) > 2.0 for v in w]
    jumps, i = [], 0
    while i < len(rows):
        if turn[i]:
            j = i
            while j < len(rows) and turn[j]: j += 1
            a, b = max(0, i - 2), min(len(rows) - 1, j + 2)
            if float(rows[b]['t_s']) - float(rows[a]['t_s']) > 8.0:
                jumps.append((float(rows[a]['t_s']), dyaw[b] - dyaw[a], sum(assoc[a:b + 1]) / (b - a + 1)))
            i = j
        else:
            i += 1
    print("  turns (start s, yaw-error change deg, assoc./frame):", " ".join(f"[{t:.0f} {d:+.1f} {n:.0f}]" for t, d, n in jumps))
    own = [d - m for d, m in zip(dyaw, myaw)]
    for win in (10, 20, 40):
        n = 2 * win
        ch = [own[k + n] - own[k] for k in range(0, len(rows) - n, 5) if not any(turn[max(0, k - 20):k + n + 21])]
        walk = rms(ch) / math.sqrt(win)
        q = (speed * math.radians(walk)) ** 2
        pred = math.sqrt(math.sqrt(2.0) * (q * gps_sigma ** 6) ** 0.25)
        print(f"  map heading walk on straights, {win:2d} s windows (n {len(ch)}): {walk:.2f} deg/sqrt(s) "
              f"-> cross-track floor {pred:.2f} m")

for p in sys.argv[1:]:
    main(p)
