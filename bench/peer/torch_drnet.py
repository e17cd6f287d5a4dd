#!/usr/bin/env python3
"""The PyTorch peer of bench_step (bench/README.md): the networks of docs/model.md with its losses and
Adam step, built to match models/net/branch.hpp, models/net/fusion.hpp, models/net/dr_net.hpp and
layers/cheb_conv.hpp exactly, on the graph that `bench_step --export-graph` wrote.

  torch_drnet.py --graph FILE --case id|exp|fusion|e2e|cheb [--batch B] [--warmup W] [--steps S]
                 [--threads T] [--sparse coo|csr] [--memory]
  torch_drnet.py --check FILE [--threads T]    same initial parameters and batch as ours
                                               (bench_step --check): compares the loss terms,
                                               gradient norms and the loss after one Adam step
  torch_drnet.py --blas                        which BLAS / OpenBLAS core torch runs on

Prints one JSON line per run (the same fields as bench_step). Layout choice (the peer's best):
inside a ChebConv stack the activations are [V, B, F], so one sparse product L @ X[V, B*F]
serves the whole batch, the Chebyshev terms are applied by the recurrence (T_2 never
materialised), and the dense part is ONE GEMM [V*B, K*F] @ Theta, as in our kernel.
"""
import argparse
import ctypes
import json
import math
import os
import statistics
import sys
import time
import warnings

import numpy as np
import torch

F32, LEAKY = torch.float32, 0.1


def read_safetensors(path):
    """-> (tensors: name -> np.ndarray, metadata: dict); the format of layers/safetensors.hpp."""
    dtypes = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "I32": np.int32, "U8": np.uint8}
    with open(path, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        header = json.loads(f.read(n))
        buf = f.read()
    meta = header.pop("__metadata__", {})
    out = {}
    for name, e in header.items():
        b, end = e["data_offsets"]
        out[name] = np.frombuffer(buf[b:end], dtype=dtypes[e["dtype"]]).reshape(e["shape"]).copy()
    return out, meta


def make_operator(t, V, layout):
    """The scaled Laplacian L~ (V x V) from the CSR arrays, as a torch sparse COO or CSR tensor."""
    rp, col, val = (torch.from_numpy(t[k]) for k in ("graph.row_ptr", "graph.col", "graph.val"))
    col = col.to(torch.int64)
    if layout == "csr":
        warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")
        return torch.sparse_csr_tensor(rp, col, val, size=(V, V))
    row = torch.repeat_interleave(torch.arange(V), rp[1:] - rp[:-1])
    return torch.sparse_coo_tensor(torch.stack([row, col]), val, (V, V)).coalesce()


def spmm(L, X):
    return torch.sparse.mm(L, X) if L.layout == torch.sparse_coo else L @ X


class Store:
    """Every parameter by its meshgrad name (layers/param_store.hpp), Glorot-uniform / zero init."""

    def __init__(self):
        self.p = {}

    def add(self, name, shape, fan=None):
        if fan:
            a = math.sqrt(6.0 / (fan[0] + fan[1]))
            t = torch.empty(shape, dtype=F32).uniform_(-a, a)
        else:
            t = torch.zeros(shape, dtype=F32)
        self.p[name] = torch.nn.Parameter(t)
        return self.p[name]


class ChebConv:
    """y = sum_k (T_k x) Theta_k + bias on x [V, B, Fin] -> [V, B, Fout]; theta [K*Fin, Fout]."""

    def __init__(self, store, name, L, fin, fout, K, bias_kind, V):
        self.L, self.K, self.kind = L, K, bias_kind
        self.theta = store.add(name + ".theta", (K * fin, fout), (fin, fout))
        self.bias = store.add(name + ".bias", (fout,) if bias_kind == "channel" else (V, 1))

    def __call__(self, x):
        V, B, F = x.shape
        x2 = x.reshape(V, B * F)
        ts = [x2]
        if self.K > 1:
            ts.append(spmm(self.L, x2))
        for _ in range(2, self.K):
            ts.append(2.0 * spmm(self.L, ts[-1]) - ts[-2])  # T_k = 2 L~ T_(k-1) - T_(k-2)
        tcat = torch.cat([t.view(V, B, F) for t in ts], dim=2).view(V * B, self.K * F)  # [V][B][K][F]
        if self.kind == "channel":
            return torch.addmm(self.bias, tcat, self.theta).view(V, B, -1)
        return (tcat @ self.theta).view(V, B, -1) + self.bias.view(V, 1, 1)


class Linear:
    """y = x W + b, W [in, out] (layers/linear.hpp)."""

    def __init__(self, store, name, fin, fout):
        self.w = store.add(name + ".weight", (fin, fout), (fin, fout))
        self.b = store.add(name + ".bias", (fout,))

    def __call__(self, x):
        return torch.addmm(self.b, x, self.w)


def leaky(x):
    return torch.nn.functional.leaky_relu(x, LEAKY)


class Branch:
    """models/net/branch.hpp: ChebConv encoder -> Dense hidden -> mu / logvar; Dense decoder, tanh."""

    def __init__(self, store, prefix, L, net, bottleneck, latent, tanh_last):
        V, d, K = net["V"], net["d"], net["K"]
        widths = list(net["enc_channels"]) + [bottleneck]
        self.V, self.d, self.tanh_last = V, d, tanh_last
        self.convs, fin = [], d
        for i, w in enumerate(widths):
            self.convs.append(ChebConv(store, f"{prefix}.enc.cheb{i}", L, fin, w, K, "channel", V))
            fin = w
        H = net["hidden"]
        self.dense = Linear(store, prefix + ".enc.dense", bottleneck * V, H)
        self.mu = Linear(store, prefix + ".enc.mu", H, latent)
        self.logvar = Linear(store, prefix + ".enc.logvar", H, latent)
        self.dec0 = Linear(store, prefix + ".dec.dense0", latent, H)
        self.dec1 = Linear(store, prefix + ".dec.dense1", H, d * V)

    def encode(self, x):  # x [B, V, d] -> mu, logvar [B, latent]
        B = x.shape[0]
        h = x.permute(1, 0, 2).contiguous()
        for i, c in enumerate(self.convs):
            last = i + 1 == len(self.convs)
            h = torch.tanh(c(h)) if last and self.tanh_last else leaky(c(h))
        hidden = self.dense(h.permute(1, 0, 2).reshape(B, -1))  # flatten [B, V*c], vertex-major
        return self.mu(leaky(hidden)), self.logvar(torch.sigmoid(hidden))

    def decode(self, z):  # z [B, latent] -> [B, V, d]
        return torch.tanh(self.dec1(leaky(self.dec0(z)))).view(z.shape[0], self.V, self.d)


class Fusion:
    """models/net/fusion.hpp: ChebConv 2d->256->128, 3 residual 128->128, 128->64, 64->d (tanh), + G_id + G_exp - G_bar."""

    def __init__(self, store, L, net):
        V, d, K = net["V"], net["d"], net["K"]
        self.convs, self.res, fin = [], set(), 2 * d

        def add(fout):
            nonlocal fin
            self.convs.append(ChebConv(store, f"fusion.cheb{len(self.convs)}", L, fin, fout, K, "vertex", V))
            fin = fout

        for w in net["fusion_pre"]:
            add(w)
        for _ in range(net["fusion_residual"]):
            self.res.add(len(self.convs))
            add(fin)
        for w in net["fusion_post"]:
            add(w)
        add(d)

    def __call__(self, g_id, g_exp, mean):  # [B, V, d] each
        x = torch.cat([g_id, g_exp], dim=2).permute(1, 0, 2).contiguous()  # G_cat
        for i, c in enumerate(self.convs):
            fx = torch.tanh(c(x)) if i + 1 == len(self.convs) else leaky(c(x))
            x = fx + x if i in self.res else fx
        return x.permute(1, 0, 2) + ((g_id + g_exp) - mean)


def l1(a, b):
    return (a - b).abs().mean()


def kl(mu, logvar):  # -1/2 sum (1 + log s^2 - mu^2 - s^2), mean over the batch
    return -0.5 * (1 + logvar - mu * mu - logvar.exp()).sum() / mu.shape[0]


class DrNet:
    PREFIX = {"id": "id.", "exp": "exp.", "fusion": "fusion.", "e2e": ""}

    def __init__(self, net, L):
        self.net, self.store = net, Store()
        self.id = Branch(self.store, "id", L, net, net["id_bottleneck"], net["latent_id"], False)
        self.exp = Branch(self.store, "exp", L, net, net["exp_bottleneck"], net["latent_exp"], True)
        self.fusion = Fusion(self.store, L, net)

    def losses(self, stage, b):
        """models/net/dr_net.hpp DrNet::losses; b: G, G_id, G_exp, eps_id, eps_exp, mean."""
        G, a_id, a_exp, L = b["G"], self.net["alpha_id_kld"], self.net["alpha_exp_kld"], {}

        def z(mu, lv, eps):
            return mu + torch.exp(0.5 * lv) * eps

        if stage == "id":
            mu, lv = self.id.encode(G)
            L["L_id"], L["L_id_kld"] = l1(self.id.decode(z(mu, lv, b["eps_id"])), b["G_id"]), kl(mu, lv)
            L["L_total"] = L["L_id"] + a_id * L["L_id_kld"]
        elif stage == "exp":
            mu, lv = self.exp.encode(G)
            L["L_exp"], L["L_exp_kld"] = l1(self.exp.decode(z(mu, lv, b["eps_exp"])), b["G_exp"]), kl(mu, lv)
            L["L_total"] = L["L_exp"] + a_exp * L["L_exp_kld"]
        elif stage == "fusion":  # eq. (4) on the frozen branches' outputs decoded from mu
            with torch.no_grad():
                id_hat, exp_hat = self.id.decode(self.id.encode(G)[0]), self.exp.decode(self.exp.encode(G)[0])
            L["L_rec"] = L["L_total"] = l1(self.fusion(id_hat, exp_hat, b["mean"]), G)
        else:  # e2e, eq. (6)
            mu_i, lv_i = self.id.encode(G)
            mu_e, lv_e = self.exp.encode(G)
            g_id_hat = self.id.decode(z(mu_i, lv_i, b["eps_id"]))
            g_exp_hat = self.exp.decode(z(mu_e, lv_e, b["eps_exp"]))
            L["L_id"], L["L_exp"] = l1(g_id_hat, b["G_id"]), l1(g_exp_hat, b["G_exp"])
            L["L_id_kld"], L["L_exp_kld"] = kl(mu_i, lv_i), kl(mu_e, lv_e)
            L["L_rec"] = l1(self.fusion(g_id_hat, g_exp_hat, b["mean"]), G)
            L["L_dis"] = (l1(self.exp.decode(self.exp.encode(g_id_hat)[0]), b["mean"]) +
                          l1(self.id.decode(self.id.encode(g_exp_hat)[0]), b["mean"]))  # eq. (5)
            L["L_total"] = ((L["L_rec"] + L["L_dis"]) + (L["L_id"] + L["L_exp"])) + \
                (a_id * L["L_id_kld"] + a_exp * L["L_exp_kld"])
        return L

    def optimizer(self, stage):
        """Adam over the stage's parameters only; the others need no grad (frozen)."""
        pre = self.PREFIX[stage]
        params = []
        for name, p in self.store.p.items():
            p.requires_grad_(name.startswith(pre))
            if p.requires_grad:
                params.append(p)
        n = self.net
        return torch.optim.Adam(params, lr=n["lr"], betas=(n["beta1"], n["beta2"]), eps=n["eps"])


def random_batch(net, B, gen):
    V, d = net["V"], net["d"]

    def u(*s):
        return torch.rand(*s, generator=gen) * 1.8 - 0.9

    mean = u(1, V, d).expand(B, V, d).contiguous()
    return {"G": u(B, V, d), "G_id": u(B, V, d), "G_exp": u(B, V, d), "mean": mean,
            "eps_id": torch.randn(B, net["latent_id"], generator=gen),
            "eps_exp": torch.randn(B, net["latent_exp"], generator=gen)}


def peak_rss_reset():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def status_bytes(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    return 0


def time_runs(warmup, steps, fn):
    for _ in range(warmup):
        fn()
    t = []
    for _ in range(steps):
        a = time.perf_counter()
        fn()
        t.append(time.perf_counter() - a)
    return t


def run_case(args, net, L):
    torch.manual_seed(1)
    gen = torch.Generator().manual_seed(7)
    V, B = net["V"], args.batch
    if args.case == "cheb":  # ChebConv 128 -> 128 forward + backward alone, x needing a grad
        store = Store()
        conv = ChebConv(store, "bench.cheb", L, 128, 128, net["K"], "channel", V)
        x = torch.randn(V, B, 128, generator=gen).requires_grad_(True)
        w = torch.randn(V, B, 128, generator=gen)

        def step():
            x.grad = None
            for p in store.p.values():
                p.grad = None
            (conv(x) * w).sum().backward()
    else:
        model = DrNet(net, L)
        batch = random_batch(net, B, gen)
        opt = model.optimizer(args.case)

        def step():
            opt.zero_grad(set_to_none=True)
            model.losses(args.case, batch)["L_total"].backward()
            opt.step()
    reset = args.memory and peak_rss_reset()
    rss_before = status_bytes("VmRSS")
    t = time_runs(args.warmup, args.steps, step)
    out = {"impl": "torch", "case": args.case, "V": V, "B": B, "threads": torch.get_num_threads(),
           "warmup": args.warmup, "steps": args.steps, "median_s": statistics.median(t), "times": t,
           "sparse": args.sparse, "torch": torch.__version__}
    if args.memory:
        out.update({"peak_rss_bytes": status_bytes("VmHWM"), "peak_reset": reset,
                    "rss_before_steps_bytes": rss_before})
        if args.case != "cheb":
            out["parameters"] = sum(p.numel() for p in model.store.p.values())
    return out


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-12)


def run_check(args):
    """Same initial parameters and batch as ours: terms, grad norms, loss after one Adam step."""
    t, meta = read_safetensors(args.check)
    net, expected = json.loads(meta["network"]), json.loads(meta["expected"])
    L = make_operator(t, net["V"], args.sparse)
    model = DrNet(net, L)
    init = {n: torch.from_numpy(t["param." + n]) for n in model.store.p}
    missing = set(k[6:] for k in t if k.startswith("param.")) ^ set(model.store.p)
    batch = {k: torch.from_numpy(t["input." + k]) for k in ("G", "G_id", "G_exp", "mean", "eps_id", "eps_exp")}
    report = {"impl": "torch", "check": args.check, "V": net["V"], "B": int(batch["G"].shape[0]),
              "parameter_name_mismatch": sorted(missing), "cases": {}}
    ok = not missing
    for stage, exp in expected.items():
        with torch.no_grad():
            for n, p in model.store.p.items():
                p.copy_(init[n])
        opt = model.optimizer(stage)
        opt.zero_grad(set_to_none=True)
        Ls = model.losses(stage, batch)
        terms = {k: float(v) for k, v in Ls.items()}
        Ls["L_total"].backward()
        gn = {n: float(p.grad.norm()) if p.grad is not None else 0.0 for n, p in model.store.p.items()}
        opt.step()
        with torch.no_grad():
            after = float(model.losses(stage, batch)["L_total"])
        e_terms = max(rel(terms[k], v) for k, v in exp["terms"].items())
        e_grad = max(rel(gn[n], v) for n, v in exp["grad_norms"].items() if v > 1e-6)
        e_after = rel(after, exp["L_total_after_step"])
        case_ok = e_terms < 1e-4 and e_grad < 1e-3 and e_after < 1e-4
        ok = ok and case_ok
        report["cases"][stage] = {"terms": terms, "max_rel_err_terms": e_terms, "max_rel_err_grad_norms": e_grad,
                                  "L_total_after_step": after, "rel_err_after_step": e_after, "ok": case_ok}
    report["ok"] = ok
    print(json.dumps(report))
    return 0 if ok else 1


def blas_info():
    """Which BLAS torch's process loaded, and the OpenBLAS core it picked (PERF-NOTES: fairness)."""
    torch.ones(64, 64) @ torch.ones(64, 64)
    libs = sorted({line.split()[-1] for line in open("/proc/self/maps")
                   if "blas" in line.lower() or "lapack" in line.lower() or "jemalloc" in line.lower()})
    info = {"blas_libs": libs, "torch": torch.__version__, "threads": torch.get_num_threads(),
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
            "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"), "LD_PRELOAD": os.environ.get("LD_PRELOAD"),
            "MALLOC_CONF": os.environ.get("MALLOC_CONF")}
    for lib in [p for p in libs if "blas" in p]:
        try:
            so = ctypes.CDLL(lib)
            for fn in ("openblas_get_corename", "openblas_get_config"):
                f = getattr(so, fn)
                f.restype = ctypes.c_char_p
                info[fn] = f().decode()
        except (OSError, AttributeError):
            pass
    return info


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--graph")
    ap.add_argument("--check")
    ap.add_argument("--blas", action="store_true")
    ap.add_argument("--case", choices=["id", "exp", "fusion", "e2e", "cheb"])
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sparse", choices=["coo", "csr"], default="coo")
    ap.add_argument("--memory", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.blas:
        print(json.dumps(blas_info()))
        return 0
    if args.check:
        return run_check(args)
    if not (args.graph and args.case):
        ap.error("give --graph FILE --case CASE, --check FILE or --blas")
    t, meta = read_safetensors(args.graph)
    net = json.loads(meta["network"])
    print(json.dumps(run_case(args, net, make_operator(t, net["V"], args.sparse))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
