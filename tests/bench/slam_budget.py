#!/usr/bin/env python3
# Error budget from a `snomote-bench slam --diag FILE.csv` (branch slam9): the horizontal error
# split along / across the true track, its correlation with an exponential average of the fixes'
# own errors (what the map-frame filter passes through), the yaw-error change over each turn
# (|commanded yaw rate| > 2 deg/s, widened by 1 s each side) and its associations per frame, and
# the random walk of the map's own heading on the straights (the best particle's yaw error less
# its map-frame yaw, over windows of 10 / 20 / 40 s that keep 10 s clear of a turn), with the
# cross-track RMS that walk gives a constant-velocity Kalman filter of 4.1 m fixes at 1 Hz:
# sqrt(sqrt(2) (q R^3)^(1/4)), q = (v sigma)^2 (src/slam/README.md, branch slam9).
# Since branch oracle12 also the map's scale walk and the vertical error's rate walk on straights.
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

    # The map's scale walk (branch oracle12): the along-track error's growth over a window of W s
    # on a straight, divided by the true distance, is the window's mean scale error; a scale that
    # walks at sigma per sqrt(s) gives adjacent windows' means a difference of variance
    # sigma^2 2 W / 3. The same for the vertical error's rate (the offset-rate walk's equivalent).
    t = col('t_s'); tx, ty = col('tx'), col('ty')
    def window(k, n):  # (mean scale error, vertical error rate) over samples k .. k + n
        d = math.hypot(tx[k + n] - tx[k], ty[k + n] - ty[k])
        return (along[k + n] - along[k]) / max(d, 1e-3), (ez[k + n] - ez[k]) / (t[k + n] - t[k])
    for win in (20, 40):
        n = 2 * win
        ds, dz = [], []
        for k in range(0, len(rows) - 2 * n, 5):
            if any(turn[max(0, k - 20):k + 2 * n + 21]): continue
            (s0, z0), (s1, z1) = window(k, n), window(k + n, n)
            ds.append(s1 - s0); dz.append(z1 - z0)
        k = math.sqrt(2.0 * win / 3.0)
        print(f"  map scale walk on straights, {win:2d} s windows (n {len(ds)}): {rms(ds) / k:.4f} /sqrt(s); "
              f"vertical rate walk {rms(dz) / k:.4f} m/s/sqrt(s)")

for p in sys.argv[1:]:
    main(p)
