#!/usr/bin/env python3
# How far the first occupied steps depart from a zone's all-day comfort law (docs/perfect-model-gap.md,
# "The arrival offsets"): per zone, PMV ≈ a + b·T + c·RH by least squares over every occupied step of a
# recording, then the mean residual (recorded − law) at the k-th occupied step after an arrival (k = 0..3)
# and at the other occupied steps. An analysis aid, standard library only; nothing at run time uses it.
#
# usage: scripts/arrival-offsets.py CSVDIR [CSVDIR ...]
#   CSVDIR from `mb2c recordings export --csv CSVDIR REC.mcap`.
import csv, sys

STEPS = 4


def lstsq(rows, ys):
    """Normal equations, Gauss–Jordan with partial pivoting."""
    n = len(rows[0])
    a = [[sum(x[i] * x[j] for x in rows) for j in range(n)] + [sum(x[i] * y for x, y in zip(rows, ys))] for i in range(n)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        for r in range(n):
            if r != c:
                f = a[r][c] / a[c][c]
                a[r] = [u - f * v for u, v in zip(a[r], a[c])]
    return [a[i][n] / a[i][i] for i in range(n)]


def mean(v):
    return sum(v) / len(v) if v else float('nan')


def zone_rows(obs, z):
    """(x = (1, T, RH), PMV, k) of each occupied step; k = its index after the arrival, STEPS for later ones."""
    out, before, since = [], False, None
    for r in obs:
        occupied = r[f'environment.occupied.{z}'] in ('true', 'True', '1')
        since = (0 if not before else None if since is None else since + 1) if occupied else None
        before = occupied
        pmv = float(r[f'zones.{z}.pmv'])
        if occupied and pmv != 0.0:
            x = [1.0, float(r[f'zones.{z}.air_temperature_c']), float(r[f'zones.{z}.relative_humidity_pct'])]
            out.append((x, pmv, min(since, STEPS) if since is not None else STEPS))
    return out


for d in sys.argv[1:]:
    obs = list(csv.DictReader(open(f'{d}/obs.csv')))
    zones = sum(1 for k in obs[0] if k.startswith('zones.') and k.endswith('.pmv'))
    print(d)
    for z in range(zones):
        rows = zone_rows(obs, z)
        coef = lstsq([x for x, _, _ in rows], [y for _, y, _ in rows])
        res = [(y - sum(c * v for c, v in zip(coef, x)), k) for x, y, k in rows]
        cells = ' '.join(
            f"{'k' + str(j) if j < STEPS else 'later'} {mean([r for r, k in res if k == j]):+.3f} (n {sum(1 for _, k in res if k == j)})"
            for j in range(STEPS + 1))
        print(f"  zone {z}: {coef[1]:+.3f} per K, {coef[2]:+.4f} per % RH | mean residual {cells}")
