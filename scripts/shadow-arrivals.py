#!/usr/bin/env python3
# The first occupied observation's PMV against its air temperature, recorded and predicted one step ahead,
# pooled over recordings (docs/perfect-model-gap.md, "The first occupied quarter-hour"). An analysis aid,
# standard library only; nothing at run time uses it.
#
# usage: scripts/shadow-arrivals.py SHADOW.json CSVDIR [SHADOW.json CSVDIR ...]
#   SHADOW.json from `mb2c shadow REC.mcap --model M.enn --horizon 1 --out SHADOW.json` (its last track is read),
#   CSVDIR from `mb2c recordings export --csv CSVDIR REC.mcap` of the same recording.
import json, csv, sys
def load(js, csvdir):
    d = json.load(open(js)); tr = d['tracks'][-1]
    obs = {int(r['stamp.sim_time_s']): r for r in csv.DictReader(open(f'{csvdir}/obs.csv'))}
    out = []
    for s in tr['steps']:
        if not s['horizon_signed']: continue
        r0 = obs.get(s['sim_time_s']); r = obs.get(s['sim_time_s'] + 900)
        if r is None or r0 is None: continue
        for z, e in enumerate(s['horizon_signed']):
            if float(r0[f'zones.{z}.pmv']) == 0.0 and float(r[f'zones.{z}.pmv']) != 0.0:
                p = float(r[f'zones.{z}.pmv'])
                out.append((float(r[f'zones.{z}.air_temperature_c']), p, p + e['pmv']))
    return out
def slope(x, y):
    n = len(x); mx = sum(x) / n; my = sum(y) / n
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)
rows = []
args = sys.argv[1:]
for js, c in zip(args[::2], args[1::2]):
    rows += load(js, c)
x = [r[0] for r in rows]; t = [r[1] for r in rows]; p = [r[2] for r in rows]
err = [b - a for a, b in zip(t, p)]
print(f"{len(rows)} arrivals: recorded PMV {sum(t)/len(t):+.3f}, {slope(x, t):.3f}/K; predicted {sum(p)/len(p):+.3f}, {slope(x, p):.3f}/K; error {sum(err)/len(err):+.3f}, rms {(sum(e*e for e in err)/len(err))**.5:.3f}")
