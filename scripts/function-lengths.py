#!/usr/bin/env python3
"""The longest functions of the product code (src/ of every crate under shared/ and services/,
without #[cfg(test)] modules), longest first: `scripts/function-lengths.py [N] [--max LINES]`.
With --max, exits 1 if any function is longer (the layout's ~150-line rule)."""
import pathlib, re, sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
FN = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+"C"\s+)?fn\s+(\w+)')

def strip(line):
    # Drops comments and the contents of string and char literals, so braces in them do not count.
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return line.split('//', 1)[0]

def functions(path):
    lines = path.read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        if re.match(r'^\s*#\[cfg\(test\)\]', lines[i]):
            break  # test modules sit at the end of a file in this code base
        m = FN.match(lines[i])
        if m:
            depth, started, j = 0, False, i
            while j < len(lines):
                s = strip(lines[j])
                if not started and ';' in s and '{' not in s:
                    break  # a declaration without a body (trait method, extern)
                depth += s.count('{') - s.count('}')
                started = started or '{' in s
                if started and depth <= 0:
                    out.append((j - i + 1, f'{path.relative_to(ROOT)}:{i + 1}', m.group(7)))
                    break
                j += 1
            i = j + 1 if started else i + 1
            continue
        i += 1
    return out

def main():
    args = sys.argv[1:]
    limit = None
    if '--max' in args:
        k = args.index('--max'); limit = int(args[k + 1]); del args[k:k + 2]
    n = int(args[0]) if args else 15
    found = []
    for top in ('shared', 'services'):
        for p in sorted((ROOT / top).glob('*/src/**/*.rs')):
            if p.name == 'tests.rs':
                continue
            found += functions(p)
    found.sort(reverse=True)
    for length, where, name in found[:n]:
        print(f'{length:5}  {name:40} {where}')
    if limit is not None:
        over = [f for f in found if f[0] > limit]
        if over:
            print(f'{len(over)} functions over {limit} lines', file=sys.stderr)
            sys.exit(1)

main()
