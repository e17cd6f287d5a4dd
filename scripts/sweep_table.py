#!/usr/bin/env python3
"""The sweep's table (scripts/sweep.sh): ours against the bilinear model and the linear composite
on E_avd, E_id and E_exp (authors' protocol, means with 95 % intervals) for every setting.

    python3 scripts/sweep_table.py --out OUT [--config FILE] SETTING...

Reads OUT/SETTING/eval/metrics.json, writes OUT/sweep.md and OUT/sweep.json. "E_id: ours below
both" is "yes" when our E_id interval lies below both linear models' intervals (intervals apart),
"overlap" when our mean is below both but an interval overlaps, "no" otherwise.
"""
import argparse
import json
import os
import sys

DESCRIPTION = {
    "demo": "the demo's data (tuned on): 60 x 20, jitter 0.3, hinge 15, 100 modes, seed 1",
    "e12": "12 expressions",
    "e30": "30 expressions",
    "jitter0": "intensity jitter 0",
    "jitter6": "intensity jitter 0.6",
    "hinge0": "jaw hinge off",
    "modes30": "identities from 30 identity modes",
    "seed2": "identities of data seed 2",
}
METRICS = ("E_avd", "E_id", "E_exp")


def method_row(methods, prefix):
    rows = [m for m in methods if m["label"].startswith(prefix)]
    if not rows:
        raise SystemExit(f"sweep_table.py: no method labelled '{prefix}...' in metrics.json")
    m = rows[0]
    return m["label"], {k: m["authors"][k] for k in METRICS}


def verdict(ours, others):
    lo, hi = ours["ci95"]
    if all(hi < o["ci95"][0] for o in others):
        return "yes"
    if all(ours["mean"] < o["mean"] for o in others):
        return "overlap"
    return "no"


def cell(m, digits):
    lo, hi = m["ci95"]
    return f"{m['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--config", default="configs/demo.json")
    ap.add_argument("settings", nargs="+")
    a = ap.parse_args()
    table = []
    for s in a.settings:
        path = os.path.join(a.out, s, "eval", "metrics.json")
        try:
            with open(path) as f:
                metrics = json.load(f)
        except (OSError, ValueError) as e:
            sys.exit(f"sweep_table.py: {path}: {e}")
        rows = dict(method_row(metrics["methods"], p) for p in ("Ours", "Bilinear", "Linear composite"))
        labels = list(rows)
        ours, bil, lin = (rows[k] for k in labels)
        table.append({
            "setting": s,
            "description": DESCRIPTION.get(s, s),
            "tuned_on": s == "demo",
            "expressions": metrics["data"]["expressions"],
            "methods": rows,
            "E_id_below_both": verdict(ours["E_id"], [bil["E_id"], lin["E_id"]]),
            "E_exp_below_both": verdict(ours["E_exp"], [bil["E_exp"], lin["E_exp"]]),
        })
    with open(os.path.join(a.out, "sweep.json"), "w") as f:
        json.dump({"config": a.config, "protocol": "authors", "settings": table}, f, indent=1)
    lines = [
        f"# Sweep of synth settings ({a.config}, authors' protocol, mm, 95 % intervals over the "
        "10 test identities)",
        "",
        "| setting | method | E_avd | E_id | E_exp |",
        "|---|---|---|---|---|",
    ]
    for t in table:
        for i, (label, m) in enumerate(t["methods"].items()):
            name = t["description"] if i == 0 else ""
            lines.append(f"| {name} | {label} | {cell(m['E_avd'], 3)} | {cell(m['E_id'], 4)} | "
                         f"{cell(m['E_exp'], 4)} |")
    lines += ["", "| setting | ours' E_id below both linear models | ours' E_exp below both |",
              "|---|---|---|"]
    lines += [f"| {t['description']} | {t['E_id_below_both']} | {t['E_exp_below_both']} |" for t in table]
    with open(os.path.join(a.out, "sweep.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
