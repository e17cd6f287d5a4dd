#!/usr/bin/env python3
"""Where a run's E_id comes from: per test identity, per training stage, beside the linear models.

    PYTHONPATH=build/python python3 scripts/diagnose_eid.py --run RUN --prep PREP --eval EVAL

EVAL is `meshgrad eval`'s output folder for RUN (its metrics.json gives the test identities and
the baselines' per-identity E_id). For each stage checkpoint of RUN (id, fusion, e2e best and the
final model) it decodes the identity mesh D_id(E_id(S)) of every test mesh S and computes E_id in
the authors' protocol (each identity's meshes rigidly aligned, all vertices, to its first; per
vertex the RMS distance to their mean; mean over vertices, mm), and splits each identity's spread
into the part the codes carry: the RMS over its meshes of |z_id - mean z_id| in the encoder's
units. The final checkpoint's figures must equal metrics.json's (checked, 1e-6 mm). Prints one
table per identity and a summary; --json FILE writes them.
"""
import argparse
import json
import os
import sys

import numpy as np

import meshgrad as mg


def spread(meshes):
    """E_id / E_exp of one group as docs/evaluation.md defines it (authors' protocol)."""
    first = meshes[0]
    aligned = np.stack([first] + [mg.metrics.align_to(m, first) for m in meshes[1:]])
    mean = aligned.mean(axis=0)
    return float(np.sqrt(((aligned - mean) ** 2).sum(axis=2).mean(axis=0)).mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--prep", required=True)
    ap.add_argument("--eval", required=True)
    ap.add_argument("--json")
    a = ap.parse_args()
    with open(os.path.join(a.eval, "metrics.json")) as f:
        metrics = json.load(f)
    with open(os.path.join(a.prep, "manifest.json")) as f:
        manifest = json.load(f)
    meshes = np.load(os.path.join(a.prep, "meshes.npy"))
    if manifest.get("layout") != "fwh" or not manifest.get("grid"):
        sys.exit(f"diagnose_eid.py: {a.prep}/manifest.json: layout, expected an fwh grid")
    n_exp = manifest["counts"]["expressions"]
    names = manifest["identities"]
    tests = metrics["data"]["test_identities"]
    groups = {t: range(names.index(t) * n_exp, (names.index(t) + 1) * n_exp) for t in tests}
    baselines = {m["label"]: m["authors"]["E_id"]["values"] for m in metrics["methods"]
                 if m["kind"] in ("bilinear", "linear") and m["authors"]["E_id"]}
    ours_eval = next(m for m in metrics["methods"] if m["kind"] == "network")["authors"]["E_id"]["values"]
    stages = [s for s in ("id", "fusion", "e2e") if os.path.exists(os.path.join(a.run, s, "best.safetensors"))]
    result = {"stages": {}, "baselines": baselines, "test_identities": tests}
    for s in stages + ["final"]:
        ckpt = "" if s == "final" else f"{s}/best.safetensors"
        model = mg.TrainedModel(a.run, ckpt)
        per_id, code_spread = [], []
        for t in tests:
            V = meshes[list(groups[t])].astype(np.float64)
            z_id, z_exp = model.encode(V)
            ids = model.decode_identity(z_id, z_exp)
            per_id.append(spread(list(ids)))
            code_spread.append(float(np.sqrt(((z_id - z_id.mean(axis=0)) ** 2).sum(axis=1).mean())))
        result["stages"][s] = {"E_id": per_id, "code_spread": code_spread}
    final = result["stages"]["final"]["E_id"]
    worst = max(abs(x - y) for x, y in zip(final, ours_eval))
    if worst > 1e-6:
        sys.exit(f"diagnose_eid.py: final E_id differs from {a.eval}/metrics.json by {worst:.3g} mm")
    cols = list(result["stages"]) + list(baselines)
    print("| identity | " + " | ".join(f"E_id {c}" for c in cols) + " | code spread final |")
    print("|---" * (len(cols) + 2) + "|")
    for i, t in enumerate(tests):
        vals = [result["stages"][c]["E_id"][i] for c in result["stages"]] + [baselines[c][i] for c in baselines]
        print(f"| {t} | " + " | ".join(f"{v:.4f}" for v in vals) +
              f" | {result['stages']['final']['code_spread'][i]:.4f} |")
    means = [np.mean(result["stages"][c]["E_id"]) for c in result["stages"]] + [np.mean(baselines[c]) for c in baselines]
    print("| mean | " + " | ".join(f"{v:.4f}" for v in means) +
          f" | {np.mean(result['stages']['final']['code_spread']):.4f} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
