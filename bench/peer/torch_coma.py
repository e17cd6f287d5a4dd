#!/usr/bin/env python3
"""The PyTorch peer of `bench_step --case coma` (bench/README.md): COMA's convolutional mesh
autoencoder (Ranjan et al. 2018), built to match models/net/coma.hpp and the coma variant's stage
(models/net/dr_net.hpp, Stage::AE: L_rec = mean |D(E(G)) - G|, no KL) exactly, trained with
torch.optim.SGD(momentum=0.9) as COMA trains, on the hierarchy `bench_step --export-coma` wrote
(every level's scaled Laplacian, D_l and U_l as the network uses them).

  torch_coma.py --graph FILE [--batch B] [--warmup W] [--steps S] [--threads T] [--sparse best|coo|csr] [--memory]
  torch_coma.py --check FILE [--threads T] [--sparse coo|csr]
                    same initial parameters and batch as ours (bench_step --check FILE --case coma):
                    compares L_rec, every parameter's gradient norm and L_rec after one SGD step

The layout is torch_drnet.py's: activations [V, B, F] inside the network, so each sparse product
(a Chebyshev term L~ T_(k-1), a down- or up-sampling M h) is ONE torch.sparse.mm over the whole
batch [V, B*F], the Chebyshev terms by the recurrence (T_2 never materialised), one GEMM
[V*B, K*F] @ Theta per layer with the bias in it (addmm), the ReLU in place on the GEMM's output.
--sparse best (the default for timing): COO and CSR each time 1 + 2 steps in this process first,
and the faster one runs the timed steps (which is faster depends on V and B).
"""
import argparse
import json
import os
import statistics
import sys
import warnings

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch_drnet as peer  # noqa: E402


def sparse(t, name, shape, layout):
    """CSR arrays NAME.row_ptr / .col / .val (bench_step's add_csr) as a torch sparse COO or CSR tensor."""
    rp, col, val = (torch.from_numpy(t[f"{name}.{k}"]) for k in ("row_ptr", "col", "val"))
    col = col.to(torch.int64)
    if layout == "csr":
        warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")
        return torch.sparse_csr_tensor(rp, col, val, size=shape)
    row = torch.repeat_interleave(torch.arange(shape[0]), rp[1:] - rp[:-1])
    return torch.sparse_coo_tensor(torch.stack([row, col]), val, shape).coalesce()


def hierarchy(t, net, layout):
    """-> (L~ of levels 0..n, D_l, U_l of l = 0..n-1), sparse tensors."""
    Vs, n = net["vertices"], net["levels"]
    Ls = [sparse(t, f"coma.L{l}", (Vs[l], Vs[l]), layout) for l in range(n + 1)]
    Ds = [sparse(t, f"coma.D{l}", (Vs[l + 1], Vs[l]), layout) for l in range(n)]
    Us = [sparse(t, f"coma.U{l}", (Vs[l], Vs[l + 1]), layout) for l in range(n)]
    return Ls, Ds, Us


def pool(M, h):
    """y = M h on [cols, B, F] -> [rows, B, F] (layers/pool.hpp), one sparse product for the batch."""
    V, B, F = h.shape
    return peer.spmm(M, h.reshape(V, B * F)).view(M.shape[0], B, F)


class Cheb:
    """torch_drnet.ChebConv with the bias per channel or none, and the ReLU fused (in place)."""

    def __init__(self, store, name, L, fin, fout, K, bias):
        self.L, self.K = L, K
        self.theta = store.add(name + ".theta", (K * fin, fout), (fin, fout))
        self.bias = store.add(name + ".bias", (fout,)) if bias else None

    def __call__(self, x, relu):
        V, B, F = x.shape
        x2 = x.reshape(V, B * F)
        ts = [x2]
        if self.K > 1:
            ts.append(peer.spmm(self.L, x2))
        for _ in range(2, self.K):
            ts.append(2.0 * peer.spmm(self.L, ts[-1]) - ts[-2])  # T_k = 2 L~ T_(k-1) - T_(k-2)
        tcat = torch.cat([t.view(V, B, F) for t in ts], dim=2).view(V * B, self.K * F)  # [V][B][K][F]
        y = torch.addmm(self.bias, tcat, self.theta) if self.bias is not None else tcat @ self.theta
        return (torch.relu_(y) if relu else y).view(V, B, -1)


class Coma:
    """models/net/coma.hpp: encoder ChebConv + bias + ReLU, D_l per level, Dense -> latent; decoder
    Dense -> V_n F, ReLU, per level U_l, ChebConv + bias + ReLU; ChebConv F_0 -> d without bias."""

    def __init__(self, net, Ls, Ds, Us):
        self.store, self.D, self.U = peer.Store(), Ds, Us
        n, F, K, d = net["levels"], net["filters"], net["K"], net["d"]
        self.enc, fin = [], d
        for l in range(n):
            self.enc.append(Cheb(self.store, f"ae.enc.cheb{l}", Ls[l], fin, F[l], K, True))
            fin = F[l]
        self.Vn, self.width = net["vertices"][n], fin
        self.enc_dense = peer.Linear(self.store, "ae.enc.dense", self.Vn * fin, net["latent"])
        self.dec_dense = peer.Linear(self.store, "ae.dec.dense", net["latent"], self.Vn * fin)
        self.dec = [None] * n
        for l in reversed(range(n)):  # created coarse to fine, as the decoder runs (as ours)
            self.dec[l] = Cheb(self.store, f"ae.dec.cheb{l}", Ls[l], fin, F[l], K, True)
            fin = F[l]
        self.out = Cheb(self.store, "ae.dec.out", Ls[0], fin, d, K, False)

    def encode(self, x):  # x [B, V, d] -> z [B, latent]
        B = x.shape[0]
        h = x.permute(1, 0, 2).contiguous()
        for l, c in enumerate(self.enc):
            h = pool(self.D[l], c(h, True))
        return self.enc_dense(h.permute(1, 0, 2).reshape(B, -1))  # flatten [B, V_n F], vertex-major

    def decode(self, z):  # z [B, latent] -> [V, B, d]
        h = torch.relu_(self.dec_dense(z)).view(z.shape[0], self.Vn, self.width).permute(1, 0, 2).contiguous()
        for l in reversed(range(len(self.dec))):
            h = self.dec[l](pool(self.U[l], h), True)
        return self.out(h, False)

    def loss(self, G):  # L_rec = mean |D(E(G)) - G|, G [B, V, d]
        return (self.decode(self.encode(G)).permute(1, 0, 2) - G).abs().mean()

    def optimizer(self, net):
        return torch.optim.SGD(list(self.store.p.values()), lr=net["lr"], momentum=net["momentum"], foreach=True)


def run_case(args):
    t, meta = peer.read_safetensors(args.graph)
    net = json.loads(meta["network"])
    torch.manual_seed(1)
    gen = torch.Generator().manual_seed(7)
    V, B = net["V"], args.batch
    G = torch.rand(B, V, net["d"], generator=gen) * 1.8 - 0.9

    def make(layout):
        model = Coma(net, *hierarchy(t, net, layout))
        opt = model.optimizer(net)

        def step():
            opt.zero_grad(set_to_none=True)
            model.loss(G).backward()
            opt.step()
        return model, step

    trial = {}
    if args.sparse == "best":
        for layout in ("coo", "csr"):
            trial[layout] = statistics.median(peer.time_runs(1, 2, make(layout)[1]))
        args.sparse = min(trial, key=trial.get)
    model, step = make(args.sparse)
    reset = args.memory and peer.peak_rss_reset()
    rss_before = peer.status_bytes("VmRSS")
    times = peer.time_runs(args.warmup, args.steps, step)
    out = {"impl": "torch", "case": "coma", "V": V, "B": B, "threads": torch.get_num_threads(),
           "warmup": args.warmup, "steps": args.steps, "median_s": statistics.median(times), "times": times,
           "sparse": args.sparse, "sparse_trial_s": trial, "torch": torch.__version__, "levels": net["levels"],
           "parameters": sum(p.numel() for p in model.store.p.values())}
    if args.memory:
        out.update({"peak_rss_bytes": peer.status_bytes("VmHWM"), "peak_reset": reset,
                    "rss_before_steps_bytes": rss_before})
    return out


def run_check(args):
    """Our initial parameters and batch: L_rec, gradient norms, L_rec after one SGD step."""
    t, meta = peer.read_safetensors(args.check)
    net, expected = json.loads(meta["network"]), json.loads(meta["expected"])["coma"]
    model = Coma(net, *hierarchy(t, net, args.sparse))
    missing = set(k[6:] for k in t if k.startswith("param.")) ^ set(model.store.p)
    with torch.no_grad():
        for n, p in model.store.p.items():
            if "param." + n in t:
                p.copy_(torch.from_numpy(t["param." + n]))
    G = torch.from_numpy(t["input.G"])
    opt = model.optimizer(net)
    opt.zero_grad(set_to_none=True)
    L = model.loss(G)
    terms = {"L_rec": float(L), "L_total": float(L)}
    L.backward()
    gn = {n: float(p.grad.norm()) for n, p in model.store.p.items()}
    opt.step()
    with torch.no_grad():
        after = float(model.loss(G))
    e_terms = max(peer.rel(terms[k], v) for k, v in expected["terms"].items())
    e_grads = {n: peer.rel(gn[n], v) for n, v in expected["grad_norms"].items() if v > 1e-6}
    worst = max(e_grads, key=e_grads.get)
    e_after = peer.rel(after, expected["L_total_after_step"])
    ok = not missing and e_terms < 1e-5 and e_grads[worst] < 1e-4 and e_after < 1e-5
    print(json.dumps({"impl": "torch", "case": "coma", "check": args.check, "V": net["V"], "B": int(G.shape[0]),
                      "levels": net["levels"], "vertices": net["vertices"], "sparse": args.sparse,
                      "parameter_name_mismatch": sorted(missing), "L_rec": terms["L_rec"],
                      "max_rel_err_terms": e_terms, "max_rel_err_grad_norms": e_grads[worst],
                      "worst_grad_norm": worst, "L_total_after_step": after, "rel_err_after_step": e_after,
                      "ok": ok}))
    return 0 if ok else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--graph")
    ap.add_argument("--check")
    ap.add_argument("--case", choices=["coma"], default="coma")
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sparse", choices=["best", "coo", "csr"], default="best")
    ap.add_argument("--memory", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.check:
        args.sparse = "coo" if args.sparse == "best" else args.sparse
        return run_check(args)
    if not args.graph:
        ap.error("give --graph FILE (bench_step --export-coma) or --check FILE")
    print(json.dumps(run_case(args)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
