#!/usr/bin/env python3
# Per-pair visual odometry against the truth from `snomote-bench slam --diag-vo-csv FILE`
# (branch vo14): bias and spread of the distance and yaw increments, the visual odometry's
# against the command's, on straights and in turns (|true turn| > 1 deg a pair), the lag-1
# correlation of the errors (independence) and the drift they add up to: the RMS of the summed
# heading (deg) and along-track (m) errors over consecutive windows of 10 / 30 / 60 s. Pairs without a fix use the command.
# With the ground model's columns (branch voground15): its pitch change against the true one.
# Usage: python3 tests/bench/vo_pairs.py [--json] pairs.csv [more.csv ...] (--json: one line per file)
import csv, json, math, sys

def stats(xs):
    n = len(xs)
    if n < 2:
        return 0.0, 0.0
    m = sum(xs) / n
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))

def lag1(xs):
    m = sum(xs) / len(xs)
    num = sum((a - m) * (b - m) for a, b in zip(xs, xs[1:]))
    den = sum((a - m) ** 2 for a in xs) + 1e-12
    return num / den

def corr(xs, ys):
    mx, sx = stats(xs)
    my, sy = stats(ys)
    if sx <= 0 or sy <= 0:
        return 0.0
    return sum((a - mx) * (b - my) for a, b in zip(xs, ys)) / ((len(xs) - 1) * sx * sy)

def window_rms(errs, dt, window_s):
    k = max(1, int(round(window_s / dt)))
    sums = [sum(errs[i:i + k]) for i in range(0, len(errs) - k + 1, k)]
    if not sums:
        return 0.0
    return math.sqrt(sum(s * s for s in sums) / len(sums))

def main(path, as_json=False):
    rows = list(csv.DictReader(open(path)))
    if len(rows) < 3:
        print(path, 'too few pairs')
        return
    dt = float(rows[1]['t_s']) - float(rows[0]['t_s'])
    fix = [r for r in rows if r['valid'] == '1']
    out = {'file': path, 'pairs': len(rows), 'fix_frac': round(len(fix) / len(rows), 3), 'dt_s': round(dt, 2)}
    for name, sel in (('all', lambda r: True), ('straight', lambda r: abs(float(r['true_dyaw_deg'])) <= 1.0),
                      ('turn', lambda r: abs(float(r['true_dyaw_deg'])) > 1.0)):
        f = [r for r in fix if sel(r)]
        if len(f) < 2:
            continue
        vd = [float(r['vo_dx']) - float(r['true_dx']) for r in f]
        cd = [float(r['cmd_d']) * math.cos(math.radians(float(r['cmd_dyaw_deg'])) / 2) - float(r['true_dx']) for r in f]
        vy = [float(r['vo_dyaw_deg']) - float(r['true_dyaw_deg']) for r in f]
        cy = [float(r['cmd_dyaw_deg']) - float(r['true_dyaw_deg']) for r in f]
        td = sum(float(r['true_dx']) for r in f)
        for k, xs in (('vo_dist', vd), ('cmd_dist', cd), ('vo_yaw', vy), ('cmd_yaw', cy)):
            m, s = stats(xs)
            out[f'{name}_{k}_bias'] = round(m, 4)
            out[f'{name}_{k}_sd'] = round(s, 4)
        out[f'{name}_vo_dist_bias_frac'] = round(sum(vd) / td, 4)
        out[f'{name}_cmd_dist_bias_frac'] = round(sum(cd) / td, 4)
        out[f'{name}_n'] = len(f)
    # Over every pair (no fix: the command), as the filter would see it.
    vy_all, cy_all, vr_all, cr_all = [], [], [], []
    for r in rows:
        t_d = float(r['true_dx'])
        c_d = float(r['cmd_d']) * math.cos(math.radians(float(r['cmd_dyaw_deg'])) / 2)
        cy = float(r['cmd_dyaw_deg']) - float(r['true_dyaw_deg'])
        vy_all.append(float(r['vo_dyaw_deg']) - float(r['true_dyaw_deg']) if r['valid'] == '1' else cy)
        cy_all.append(cy)
        # distance ratio error per pair, per metre: (est - true) / mean step
        v_d = float(r['vo_dx']) if r['valid'] == '1' else c_d
        vr_all.append(v_d - t_d)
        cr_all.append(c_d - t_d)
    for w in (10, 30, 60):
        # The error summed over consecutive windows of w seconds: the heading (deg) and the
        # along-track distance (m) an integration of these increments alone drifts by.
        out[f'vo_yaw_drift_{w}s_deg'] = round(window_rms(vy_all, dt, w), 3)
        out[f'cmd_yaw_drift_{w}s_deg'] = round(window_rms(cy_all, dt, w), 3)
        out[f'vo_dist_drift_{w}s_m'] = round(window_rms(vr_all, dt, w), 3)
        out[f'cmd_dist_drift_{w}s_m'] = round(window_rms(cr_all, dt, w), 3)
    # The ground model's body pitch change against the truth (branch voground15), and how much
    # of the distance error the true pitch change explains (correlation over the fixes).
    if fix and 'vo_dpitch_deg' in fix[0]:
        tp = [float(r['true_dpitch_deg']) for r in fix]
        vp = [float(r['vo_dpitch_deg']) for r in fix]
        de = [float(r['vo_dx']) - float(r['true_dx']) for r in fix]
        out['true_dpitch_sd_deg'] = round(stats(tp)[1], 4)
        out['vo_dpitch_err_sd_deg'] = round(stats([a - b for a, b in zip(vp, tp)])[1], 4)
        out['vo_dpitch_corr'] = round(corr(vp, tp), 3)
        out['vo_dist_err_corr_true_dpitch'] = round(corr(de, tp), 3)
    out['vo_yaw_lag1'] = round(lag1(vy_all), 3)
    out['vo_dist_lag1'] = round(lag1(vr_all), 3)
    if as_json:
        print(json.dumps(out))
        return
    for k, v in out.items():
        print(f'{k}: {v}')
    print()

if __name__ == '__main__':
    as_json = '--json' in sys.argv[1:]
    for p in sys.argv[1:]:
        if p != '--json':
            main(p, as_json)
