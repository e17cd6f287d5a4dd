#!/usr/bin/env python3
"""The tables of bench/dist.sh: reads its JSON lines (bench_dist and torch_ddp.py output), prints
them and writes them as the "dist" section of bench/RESULTS.md (compare_table.py's section writer).

  dist_table.py RESULTS.jsonl [MORE.jsonl ...] bench/RESULTS.md [--no-write]

Several logs (runs of dist.sh) pool their repetitions. Per case and setup: the median over repetitions of each run's median s/step; ratios are medians of
the PAIRED per-repetition ratios (runs alternate A B A B). The scaling model (docs/scale-out.md)
uses only lines of this log: the paper network's gradient bytes, its 1-process step time at each
per-rank batch, and the small-collective round trip measured here.
"""
import json
import math
import os
import statistics
import sys
from collections import defaultdict

from compare_table import SPIN_OK, write_section

SETUPS = ["1x2", "2x1", "2x1 shard"]
NAMES = {"1x2": "1 process x 2 threads", "2x1": "mpirun -np 2 x 1 thread", "2x1 shard": "mpirun -np 2 x 1 thread, --shard-optimizer"}
NODES, LINKS_GBIT = [2, 8, 32], [10, 100]


def load(paths):
    d = {"head": {}, "heads": [], "spins": defaultdict(list), "runs": defaultdict(dict), "allreduce": [], "param": None,
         "scale_ar": None, "scale": {}}
    # Repetitions are keyed (log, rep): several logs of the same setups pool their repetitions.
    lines = [(i, line.strip()) for i, path in enumerate(paths) for line in open(path)]
    for i, line in lines:
        if not line.startswith("{"):
            continue
        j = json.loads(line)
        if "command" in j:
            d["head"] = d["head"] or j
            d["heads"].append(j)
        elif "spin_check" in j:
            d["spins"][j["before"]].append(j["spin_check"])
        elif j.get("kind") == "param_count":
            d["param"] = j
        elif j.get("kind") == "allreduce":
            if j["setup"].startswith("scale"):
                d["scale_ar"] = j
            else:
                d["allreduce"].append(j)
        elif j.get("setup", "").startswith("scale"):
            d["scale"][j["B"]] = j
        elif j.get("kind") == "step":
            d["runs"][(j["case"], j["impl"], j["setup"])][(i, j["rep"])] = j
    return d


def short(path):
    """configs/paper.json rather than the absolute path dist.sh passes."""
    return os.path.join(*path.split(os.sep)[-2:]) if path else ""


def med(xs):
    return statistics.median(xs) if xs else None


def f(x, digits=4):
    return "—" if x is None else f"{x:.{digits}g}"


def mb(x):
    return "—" if x is None else f"{x / 1e6:.1f}"


def paired(a, b):
    """Median and range of a[r] / b[r] over the repetitions both have."""
    r = [a[k]["median_s"] / b[k]["median_s"] for k in a if k in b and b[k]["median_s"] > 0]
    if not r:
        return "—"
    return f"{statistics.median(r):.2f}" + (f" ({min(r):.2f}–{max(r):.2f})" if len(r) > 1 else "")


def step_tables(d):
    lines = []
    cases = sorted({k[0] for k in d["runs"]}, key=lambda c: {"e2e": 0, "id": 1}.get(c, 9))
    for c in cases:
        one = d["runs"].get((c, "meshgrad", "1x2"), {})
        any_run = next(iter(one.values()), None) or next(iter(d["runs"][next(k for k in d["runs"] if k[0] == c)].values()))
        spin = d["spins"].get(c, [])
        lines += ["", f"**{c}**, V = {any_run['V']}, global batch B = {any_run['B']} "
                  f"(spin before each repetition: {', '.join(f'{s:.2f}' for s in spin) or '?'}{' noisy' if any(s < SPIN_OK for s in spin) else ''}):", "",
                  "| setup | ours s/step | 1 process / this | torch s/step | torch 1 process / this | torch / ours |",
                  "|---|---|---|---|---|---|"]
        t_one = d["runs"].get((c, "torch", "1x2"), {})
        for s in SETUPS:
            o, t = d["runs"].get((c, "meshgrad", s), {}), d["runs"].get((c, "torch", s), {})
            if not o and not t:
                continue
            lines.append(f"| {NAMES[s]} | {f(med([r['median_s'] for r in o.values()]))} | {paired(one, o)} | "
                         f"{f(med([r['median_s'] for r in t.values()]))} | {paired(t_one, t) if t else '—'} | "
                         f"{paired(t, o) if t else '—'} |")
        lines += ["", "| setup | gradient MB (arena x 4) | MB sent / rank / step | reduce wait + sum s | gather s | "
                  "buckets sent before backward ended | Adam m+v MB / rank | peak RSS GB / rank |", "|---|---|---|---|---|---|---|---|"]
        for s in SETUPS:
            o = list(d["runs"].get((c, "meshgrad", s), {}).values())
            if not o:
                continue
            sy = [r["sync"] for r in o if "sync" in r]
            g = lambda k: med([x[k] for x in sy]) if sy else None  # noqa: E731
            adam = med([max(r["adam_state_bytes_per_rank"]) for r in o])
            rss = med([max(r["peak_rss_bytes_per_rank"]) for r in o])
            be = f"{f(g('buckets_before_end'))} of {o[0]['buckets']}" if sy else "—"
            lines.append(f"| {NAMES[s]} | {mb(o[0]['grad_bytes'])} | {mb(g('comm_bytes_sent'))} | {f(g('reduce_wait_s_max_rank'), 3)} | "
                         f"{f(g('gather_s_max_rank'), 3)} | {be} | {mb(adam)} | {rss / 1e9:.2f} |")
    return lines


def allreduce_lines(d):
    lines = []
    for a in d["allreduce"] + ([d["scale_ar"]] if d["scale_ar"] else []):
        lines.append(f"- {a['ranks']} ranks, {mb(a['grad_bytes'])} MB of gradients (V = {a['V']}"
                     f"{', ' + short(a['config']) if a['config'] else ''}, {a['buckets']} buckets): begin + reduce + allgather_grads "
                     f"{f(a['median_s'], 3)} s (reduce {f(a['reduce_wait_s'], 3)} s, gather {f(a['gather_s'], 3)} s), "
                     f"bus bandwidth {a['busbw_bytes_per_s'] / 1e9:.2f} GB/s; one-number collective {a['small_collective_s'] * 1e6:.0f} µs.")
    return lines


def scale_lines(d):
    """docs/scale-out.md's projection: ring reduce-scatter + allgather, per node 1 rank x 2 threads."""
    p, ar, sc = d["param"], d["scale_ar"] or (d["allreduce"][0] if d["allreduce"] else None), d["scale"]
    if not p or not sc or not ar:
        return []
    B = max(sc)  # the global batch: the largest per-rank batch measured is the 1-node step
    t1, nbytes, alpha = sc[B]["median_s"], p["grad_bytes"], ar["small_collective_s"]
    lines = ["", f"Scaling model inputs: {short(p['config']) or 'the default config'} at V = {p['V']} "
             f"({'triangulated grid stand-in' if p['stand_in_graph'] else 'face graph'}): {p['parameters']} parameters, "
             f"{mb(nbytes)} MB of gradients; its e2e step, 1 process x 2 threads, per-rank batch b: "
             + ", ".join(f"b = {b}: {f(sc[b]['median_s'], 3)} s" for b in sorted(sc))
             + f"; latency term α = {alpha * 1e6:.0f} µs (one-number collective, loopback: a lower bound for a network).", "",
             f"Projected e2e step at global batch {B} (each node 1 rank x 2 threads like this machine, per-rank batch ⌈{B}/N⌉; "
             "no overlap: t = t_c(b) + 2 (N-1)/N S/β + 2 (N-1) α; reduce-scatter hidden in backward: t = t_c(b) + (N-1)/N S/β + (N-1) α; "
             f"efficiency = t_c({B}) / (N t)):", "",
             "| nodes N | link | b | t_c(b) s | comm s (ring) | step s, no overlap | efficiency | step s, RS overlapped | efficiency |",
             "|---|---|---|---|---|---|---|---|---|"]
    for n in NODES:
        b = math.ceil(B / n)
        if b not in sc:
            continue
        tc = sc[b]["median_s"]
        for gbit in LINKS_GBIT:
            beta = gbit * 1e9 / 8
            comm = 2 * (n - 1) / n * nbytes / beta + 2 * (n - 1) * alpha
            half = (n - 1) / n * nbytes / beta + (n - 1) * alpha
            t_no, t_ov = tc + comm, tc + half
            lines.append(f"| {n} | {gbit} Gb/s | {b} | {tc:.3f} | {comm:.3f} | {t_no:.3f} | {t1 / (n * t_no):.2f} | "
                         f"{t_ov:.3f} | {t1 / (n * t_ov):.2f} |")
    return lines


def table(d):
    h = d["head"]
    lines = ["## Data parallelism (mpirun)", "",
             f"Run {h.get('date', '?')} on {h.get('cpu', '?')} ({h.get('cores', '?')} cores, AVX-512 "
             f"{'yes' if h.get('avx512') else 'no'}), {h.get('mpirun', '?')}, load average at the start {h.get('load', '?')}; "
             f"alternating repetitions of {h.get('warmup', '?')} warm-up + {h.get('steps', '?')} timed steps "
             f"({', '.join(str(x['reps']) for x in d['heads'])} per run; the tables pool the runs' repetitions).",
             "Command: " + "; then ".join(f"`{x['command']}` ({x['date']}, load {x['load']})" for x in d["heads"]) + ".",
             "Step = the trainer's distributed step (bench/bench_dist.cpp); torch = bench/peer/torch_ddp.py "
             "(DistributedDataParallel, gloo, loopback). Ratios > 1: the setup of the row is faster than 1 process "
             "(or ours faster than torch); in brackets the range over repetitions."]
    if not any(k[1] == "torch" for k in d["runs"]):
        lines.append("**No peer runs** (PyTorch not installed, scripts/install-deps.sh --bench, or --no-peer).")
    elif any(not x.get("peer", True) for x in d["heads"]):
        lines.append("Some runs had no peer (--no-peer or PyTorch missing); a torch cell left empty was not measured.")
    lines += step_tables(d)
    lines += ["", "Gradient allreduce alone (no backward; the slowest rank's median):", ""] + allreduce_lines(d)
    lines += scale_lines(d)
    return "\n".join(lines) + "\n"


def main():
    args = [a for a in sys.argv[1:] if a != "--no-write"]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    body = table(load(args[:-1]))
    print(body)
    if "--no-write" not in sys.argv[1:]:
        write_section(args[-1], "dist", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
