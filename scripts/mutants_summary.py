#!/usr/bin/env python3
"""Summarise a cargo-mutants run (mutants.out/outcomes.json) per production directory:
caught / missed / timeout / unviable, the caught fraction of the viable mutants (caught +
missed + timeout; a timed-out mutant did not pass the tests, so it counts as caught, and its
number is shown apart) with its 95 % Wilson interval, and the missed mutants by name. A mutant
whose *build* passed the time limit was never tested: it is listed apart, not counted.

Usage: python3 scripts/mutants_summary.py [mutants.out ...] > summary.md
(several runs, e.g. the strata of `just mutants-sample`, are summed into one table)
"""
import json
import math
import sys
from collections import defaultdict


def wilson(k, n, z=1.96):
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def main():
    roots = sys.argv[1:] or ["mutants.out"]
    runs = [json.load(open(f"{root}/outcomes.json")) for root in roots]
    data = runs[0]
    rows = defaultdict(lambda: defaultdict(int))
    missed = []
    build_timeouts = []
    for o in (o for run in runs for o in run["outcomes"]):
        sc = o["scenario"]
        if not isinstance(sc, dict) or "Mutant" not in sc:
            continue
        m = sc["Mutant"]
        d = "/".join(m["file"].split("/")[:2])
        s = o["summary"]
        phases = o.get("phase_results") or [{}]
        if s == "Timeout" and phases[-1].get("phase") == "Build":
            # The build, not the tests, passed its limit (a cold copy of target/): the mutant
            # was never tested, so it is listed apart and left out of the fractions.
            build_timeouts.append(m["name"])
            continue
        rows[d][s] += 1
        if s == "MissedMutant":
            missed.append(m["name"])
    for run in runs:
        print(f"cargo-mutants {run.get('cargo_mutants_version', '?')}, "
              f"{run.get('start_time', '?')} – {run.get('end_time', '?')}")
    print()
    print("| directory | mutants | caught | missed | timeout | unviable | caught / viable | 95 % interval |")
    print("|---|---|---|---|---|---|---|---|")
    tot = defaultdict(int)
    for d in sorted(rows):
        r = rows[d]
        for k, v in r.items():
            tot[k] += v
        line(d, r)
    line("**all**", tot)
    if build_timeouts:
        print(f"\nNot tested, the build passed its time limit ({len(build_timeouts)}):\n")
        for n in build_timeouts:
            print(f"- `{n}`")
    print(f"\nMissed ({len(missed)}):\n")
    for n in missed:
        print(f"- `{n}`")


def line(d, r):
    c, m, t, u = (r["CaughtMutant"], r["MissedMutant"], r["Timeout"], r["Unviable"])
    viable = c + m + t
    k = c + t
    lo, hi = wilson(k, viable)
    frac = f"{100 * k / viable:.1f} %" if viable else "—"
    iv = f"{100 * lo:.1f}–{100 * hi:.1f} %" if viable else "—"
    print(f"| {d} | {c + m + t + u} | {c} | {m} | {t} | {u} | {frac} | {iv} |")


if __name__ == "__main__":
    main()
