#!/usr/bin/env python3
"""usage: scripts/frontier-place.py docs/frontier/frontier-embedded-SITE-mMM.md KWH VIOL
A run (HVAC electricity kWh, violation %) against the efficient rule-based runs of a stored frontier table, by linear
interpolation between neighbours (no extrapolation): the saving at equal violation rate and the violation reduction
at equal energy. An analysis aid, standard library only."""
import sys
md, kwh, viol = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
pts = []
for line in open(md):
    c = [x.strip() for x in line.split('|')]
    if len(c) > 10 and c[1] == 'rule-based' and c[9] == 'yes':
        pts.append((float(c[3]), float(c[5])))
pts.sort()  # by energy; violations fall as energy rises
def interp(x, xs, ys):
    for (x0, y0), (x1, y1) in zip(zip(xs, ys), zip(xs[1:], ys[1:])):
        if min(x0, x1) <= x <= max(x0, x1):
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0) if x1 != x0 else y0
    return None
e = [p[0] for p in pts]; v = [p[1] for p in pts]
fe = interp(viol, v, e)
fv = interp(kwh, e, v)
s = f"saving at equal violation {100*(fe-kwh)/fe:+.2f} %" if fe else ("beyond (fewer violations than any tuned rule-based run)" if viol < min(v) else "outside")
r = f"violation reduction at equal energy {fv-viol:+.2f} points" if fv is not None else "outside the energy range"
print(f"{s}; {r}")
