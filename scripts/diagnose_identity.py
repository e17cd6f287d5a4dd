#!/usr/bin/env python3
"""Where a trained run's identity error comes from, on the test identities' neutral faces.

    PYTHONPATH=build/python python3 scripts/diagnose_identity.py --run RUN --prep PREP --data SYNTH

SYNTH is the dataset PREP was prepared from (fwh layout). For each test identity's neutral face
it measures E_avd in the authors' protocol (Kabsch over PREP's front face, mean over it, mm):
  - linear floors: the neutral projected onto the rank-r PCA of the neutrals of the identities
    the network trained on (training minus validation, as eval's baselines), r = the run's
    latent_id and r = all of them; and the mean face;
  - the same projection in DR coordinates: the neutral's DR projected onto the rank-r PCA of the
    training neutrals' DR and decoded, the best rank-r model that is linear in DR space, so how
    far DR as a coordinate system sits from these identities;
  - the network's identity mesh D_id(E_id(neutral)) (its encoder);
  - the identity decoder's best: z_id fitted to the neutral itself (Adam on central differences of
    the mean squared vertex distance, from the encoder's code), so what D_id can represent at all;
  - how much of the neutral's normalised DR lies outside the decoder's tanh range (-1, 1).
docs/evaluation.md ("Why E_avd does not follow") quotes the demo's figures.
"""
import argparse
import json
import sys

import numpy as np

import meshgrad as mg


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--prep", required=True)
    ap.add_argument("--data", required=True, help="the dataset folder PREP was made from (fwh layout)")
    ap.add_argument("--steps", type=int, default=80, help="Adam steps of the decoder fit (default 80)")
    a = ap.parse_args()

    man = json.load(open(a.prep + "/manifest.json"))
    names = man["identities"]
    split = man["split"]
    front = np.load(a.prep + "/front_face.npy")
    model = mg.TrainedModel(a.run)
    cfg = model.config
    val_frac = cfg["train"]["validation_fraction"]
    # eval's baseline identities: training minus the validation identities, the last
    # ceil(fraction x n) of the training list, at least 1 (models/train/train.cpp validation_identities).
    train = split["train"]
    n_val = max(1, min(int(np.ceil(val_frac * len(train))), len(train) - 1))
    fit_ids = train[: len(train) - n_val]

    def neutral(i):
        return mg.read_mesh(f"{a.data}/{names[i]}/Blendshape/shape_0.obj")[0]

    def e_avd(P, V):
        A = mg.metrics.align_to(P, V, subset=front)
        return mg.metrics.average_vertex_distance(A[front], V[front])

    X = np.stack([neutral(i).ravel() for i in fit_ids])
    mu = X.mean(0)
    _, _, Vt = np.linalg.svd(X - mu, full_matrices=False)
    tests = [neutral(i) for i in split["test"]]
    ref = mg.DrReference(model.reference, model.faces)
    test_dr = [ref.encode(V) for V in tests]  # each test neutral's DR, used by every row below
    G = np.stack([ref.encode(neutral(i)).ravel() for i in fit_ids])
    g_mu = G.mean(0)
    _, _, G_Vt = np.linalg.svd(G - g_mu, full_matrices=False)
    ranks = sorted({model.latent_id, len(fit_ids)})
    print(f"{len(tests)} test identities, linear fits on {len(fit_ids)} training identities")
    for r in ranks:
        B, C = Vt[:r], G_Vt[:r]
        e = [e_avd((mu + (V.ravel() - mu) @ B.T @ B).reshape(-1, 3), V) for V in tests]
        print(f"  PCA rank {r:3d} projection of the neutral: {np.mean(e):.3f} mm")
        e_dr = [e_avd(ref.decode((g_mu + (g.ravel() - g_mu) @ C.T @ C).reshape(-1, 9)), V) for g, V in zip(test_dr, tests)]
        print(f"  the same in DR coordinates, decoded:  {np.mean(e_dr):.3f} mm")
    print(f"  mean face:                          {np.mean([e_avd(mu.reshape(-1, 3), V) for V in tests]):.3f} mm")

    lo, hi = np.load(a.run + "/norm_min.npy"), np.load(a.run + "/norm_max.npy")
    h = np.where(0.5 * (hi - lo) < 0.5e-12, 1.0, 0.5 * (hi - lo))
    enc, fit, outside = [], [], []
    for V, g in zip(tests, test_dr):
        outside.append(np.mean(np.abs((g - 0.5 * (hi + lo)) / h * 0.9) > 1))
        z_id, z_exp = model.encode(V)
        z = z_id.astype(np.float64)
        target = V - V.mean(0)

        def f(zz):
            P = model.decode_identity(zz.astype(np.float32), z_exp)
            return np.mean(np.sum((P - P.mean(0) - target) ** 2, 1))

        m, v = np.zeros_like(z), np.zeros_like(z)
        for t in range(1, a.steps + 1):
            g = np.array([(f(z + 1e-2 * e) - f(z - 1e-2 * e)) / 2e-2 for e in np.eye(len(z))])
            m, v = 0.9 * m + 0.1 * g, 0.999 * v + 0.001 * g * g
            z -= 0.03 * (m / (1 - 0.9**t)) / (np.sqrt(v / (1 - 0.999**t)) + 1e-8)
        enc.append(e_avd(model.decode_identity(z_id, z_exp), V))
        fit.append(e_avd(model.decode_identity(z.astype(np.float32), z_exp), V))
    print(f"  network, D_id(E_id(neutral)):       {np.mean(enc):.3f} mm")
    print(f"  network, z_id fitted ({a.steps} steps):     {np.mean(fit):.3f} mm")
    print(f"  normalised DR features outside (-1, 1): {100 * np.mean(outside):.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
