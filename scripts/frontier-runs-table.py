#!/usr/bin/env python3
# The KPIs of `mb2c frontier` work directories' runs as a Markdown table: a row per work directory, a column per site
# and month, each cell "reward, HVAC electricity kWh, violation %, K·h outside the setpoint band, PMV·h" (fallback steps
# appended when any). An analysis aid, standard library only.
#
# usage: scripts/frontier-runs-table.py LABEL=WORKDIR [LABEL=WORKDIR ...]
#   Several WORKDIRs may share a LABEL (one row from runs of several directories); a run's site and month are its JSON's.
import glob, json, os, sys

rows, columns = {}, set()
for arg in sys.argv[1:]:
    label, _, work = arg.partition('=')
    for path in sorted(glob.glob(os.path.join(work, 'runs', '*.json'))):
        run = json.load(open(path))
        k, b = run['kpis'], run['kpis']['building']
        cell = (f"{k['reward']:.1f}, {k['hvac_electricity_kwh']:.1f}, {100 * b['violation_rate']:.2f}, "
                f"{b['discomfort_degree_hours']:.2f}, {b['pmv_hours']:.2f}")
        cell = cell.replace('-', '−')
        if k['fallback_steps']:
            cell += f" ({k['fallback_steps']} fallback)"
        key = (run['site'], run['month'])
        columns.add(key)
        rows.setdefault(label, {})[key] = cell
columns = sorted(columns)
print('| | ' + ' | '.join(f"{site.capitalize()} month {month}" for site, month in columns) + ' |')
print('|---' * (len(columns) + 1) + '|')
for label, cells in rows.items():
    print(f'| {label} | ' + ' | '.join(cells.get(c, '–') for c in columns) + ' |')
