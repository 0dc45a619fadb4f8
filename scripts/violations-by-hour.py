#!/usr/bin/env python3
# Occupied zone-steps beyond |PMV| 0.7 by the hour their step started and the mornings' by day, and the weekday
# mornings' mean heating setpoint
# (docs/perfect-model-gap.md, Chicago January's mornings). An analysis aid, standard library only.
#
# usage: scripts/violations-by-hour.py [--skip-days D,D,...] CSVDIR [CSVDIR ...]
#   CSVDIR from `mb2c recordings export --csv CSVDIR REC.mcap`; --skip-days: days of the year (0 = 1 January) left out
#   of the "ordinary weekdays" lines (Chicago January's mild days 17, 18 and 22 January are 16,17,21).
#   Weekdays assume 1 January is a Tuesday (1991, the scenarios' year).
import collections, csv, sys

args = sys.argv[1:]
skip = set()
if args[:1] == ['--skip-days']:
    skip = {int(d) for d in args[1].split(',') if d}
    args = args[2:]
for d in args:
    obs = list(csv.DictReader(open(f'{d}/obs.csv')))
    act = {int(r['stamp.step']): r for r in csv.DictReader(open(f'{d}/action.csv'))}
    zones = sum(1 for k in obs[0] if k.startswith('zones.') and k.endswith('.pmv'))
    by_hour, ordinary, mornings = collections.Counter(), collections.Counter(), collections.Counter()
    setpoints = collections.defaultdict(list)
    for r in obs:
        step = int(r['stamp.step'])
        if step == 0:
            continue
        start = int(r['stamp.sim_time_s']) - 900  # the step this observation closes started here
        day, hour = start // 86400, (start % 86400) // 3600
        weekday = (day + 1) % 7 not in (5, 6)
        counted = weekday and day not in skip
        for z in range(zones):
            if r[f'environment.occupied.{z}'] in ('true', 'True', '1') and abs(float(r[f'zones.{z}.pmv'])) > 0.7:
                by_hour[hour] += 1
                mornings[day] += hour < 12
                ordinary[hour] += counted
        a = act.get(step - 1)
        if counted and a:
            setpoints[(start % 86400) / 3600].append(sum(float(a[f'setpoints.heating_c.{z}']) for z in range(zones)) / zones)
    print(d, 'violations', sum(by_hour.values()), 'by hour', dict(sorted(by_hour.items())))
    print('  ordinary weekdays by hour', {h: n for h, n in sorted(ordinary.items()) if n}, 'sum', sum(ordinary.values()))
    print('  before noon, by day of the year', {d: n for d, n in sorted(mornings.items()) if n}, 'sum', sum(mornings.values()))
    print('  their mean heating setpoint', ' '.join(f"{h:.2f}:{sum(v) / len(v):.1f}" for h, v in sorted(setpoints.items()) if 5.5 <= h <= 9))
