#!/usr/bin/env python3
"""The table of bench/compare.sh: reads its JSON lines (bench_step, torch_drnet.py and
torch_coma.py output), prints the table and writes it as the "compare" section of
bench/RESULTS.md (a run of only the coma case: the "compare-coma" section, so that it does not
replace the DrNet table), with the section convention of bench/results_md.hpp, atomically.

  compare_table.py RESULTS.jsonl bench/RESULTS.md [--no-write]

Per case: ours and torch = the median over repetitions of each run's median s/step; the ratio
is the median over repetitions of the PAIRED ratio torch_r / ours_r (runs r alternate A B A B).
With bench_roofline --bounds lines (bench/README.md, "Roofline bound"): the case's bound in
s/step and ours / bound, ours' median over the bound.
"""
import json
import os
import statistics
import sys
from collections import defaultdict

SPIN_OK = 1.6  # a 2-thread/1-thread spin rate below this means the second core was busy


def load(path):
    head, blas, spins, runs, mem = {}, {}, {}, defaultdict(dict), []
    extra = {"coma": {}, "sparse": {}, "chosen": {}, "bounds": {}, "bound_machine": {}}
    for line in open(path):
        line = line.strip()
        if not line.startswith("{"):
            continue
        j = json.loads(line)
        if "command" in j:
            head = j
        elif "blas_libs" in j:
            blas = j
        elif "spin_check" in j:
            spins.setdefault(j["before"], []).append(j["spin_check"])
        elif "roofline_machine" in j:
            extra["bound_machine"] = j
        elif "bound_s" in j:
            extra["bounds"][(j["case"], j["V"], j["B"])] = j
        elif j.get("memory"):
            mem.append(j)
        elif "median_s" in j:
            runs[(j["case"], j["V"], j["B"])].setdefault(j["impl"], {})[j["rep"]] = j["median_s"]
            if j["case"] == "coma" and "coma" in j:
                extra["coma"][j["V"]] = (j["coma"], j.get("parameters"))
            if j["impl"] == "torch":
                extra["sparse"].setdefault(j["case"], set()).add(j.get("sparse", "coo"))
                if "sparse_trial_s" in j:
                    extra["chosen"].setdefault((j["V"], j["B"]), []).append(j["sparse"])
    return head, blas, spins, runs, mem, extra


def sec(x):
    return "—" if x is None else f"{x:.4g}"


def gb(x):
    return f"{x / 1e9:.2f}"


def table(head, blas, spins, runs, mem, extra):
    order = {"id": 0, "exp": 1, "fusion": 2, "e2e": 3, "cheb": 4, "coma": 5}
    names = {"id": "identity branch", "exp": "expression branch", "fusion": "fusion network (branches frozen)",
             "e2e": "end to end (all terms of L_total)", "cheb": "ChebConv 128->128 fwd+bwd",
             "coma": "COMA autoencoder (L_rec, SGD momentum)"}
    lines = [
        f"Run {head.get('date', '?')} on {head.get('cpu', '?')}, {head.get('threads', '?')} threads, "
        f"{head.get('reps', '?')} alternating repetitions (ours, torch, ours, torch, ...) of "
        f"{head.get('warmup', '?')} warm-up + {head.get('steps', '?')} timed steps each.",
        f"Command: `{head.get('command', '?')}`.",
    ]
    if blas:
        lines.append(f"Peer: PyTorch {blas.get('torch')} (Debian python3-torch), OpenBLAS core "
                     f"{blas.get('openblas_get_corename', '?')} ({blas.get('openblas_get_config', 'config unknown')}), "
                     f"LD_PRELOAD {blas.get('LD_PRELOAD')} with MALLOC_CONF {blas.get('MALLOC_CONF')}, OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE unset for the peer; "
                     f"torch.sparse {'/'.join(sorted(set().union(*extra['sparse'].values()) or {'coo'})).upper()}, "
                     f"Chebyshev recurrence (T_2 not materialised).")
    else:
        lines.append("**Peer skipped: PyTorch is not installed** (bench/compare.sh --install).")
    lines += ["", "Step = zero grad + forward (stage losses) + backward + Adam step (coma: SGD with momentum 0.9); "
              "median seconds per step. "
              "Spin = 2-thread/1-thread FMA rate just before the case (about 2 = both cores free; below "
              f"{SPIN_OK} the row is marked noisy and should be rerun).", ""]
    bounds, bm = extra["bounds"], extra["bound_machine"]
    if bounds:
        bspin = bm.get("bound_spin", 0)
        noisy = ", noisy: the rates are low and the bound high, rerun" if bspin < SPIN_OK else ""
        lines += [f"Bound = the roofline bound of the case's step (bench_roofline --bounds; bench/README.md, "
                  f"\"Roofline bound\"): its GEMM FLOPs at {bm.get('peak_gflops', 0):.1f} GFLOP/s (GEMM 2048^3) "
                  f"+ the bytes it must move at {bm.get('triad_gbs', 0):.1f} GB/s (the triad), "
                  f"{bm.get('threads', '?')} threads, measured after the cases (spin {bspin:.2f}{noisy}); "
                  "ours / bound = how many times the bound ours takes.", ""]
        lines += ["| case | V | B | ours s/step | torch s/step | torch / ours | bound s/step | ours / bound | spin |",
                  "|---|---|---|---|---|---|---|---|---|"]
    else:
        lines += ["| case | V | B | ours s/step | torch s/step | torch / ours | spin |", "|---|---|---|---|---|---|---|"]
    headline = []
    for key in sorted(runs, key=lambda k: (-k[1], order.get(k[0], 9), k[2])):
        c, V, B = key
        o, t = runs[key].get("meshgrad", {}), runs[key].get("torch", {})
        om = statistics.median(o.values()) if o else None
        tm = statistics.median(t.values()) if t else None
        pairs = [t[r] / o[r] for r in o if r in t and o[r] > 0]
        ratio = statistics.median(pairs) if pairs else None
        spin = spins.get(f"{c} V{V} B{B}", [])
        spin_s = ", ".join(f"{s:.2f}" for s in spin) if spin else "?"
        noisy = any(s < SPIN_OK for s in spin)
        rs = "—" if ratio is None else f"{ratio:.2f}" + (f" ({min(pairs):.2f}–{max(pairs):.2f})" if len(pairs) > 1 else "")
        bound = bounds.get(key, {}).get("bound_s")
        bs = f"{sec(bound)} | {om / bound:.2f} | " if bound and om else "— | — | "
        lines.append(f"| {names.get(c, c)} | {V} | {B} | {sec(om)} | {sec(tm)} | {rs} | {bs if bounds else ''}"
                     f"{spin_s}{' noisy' if noisy else ''} |")
        if c == "e2e" and (ratio is not None or (bound and om)):
            peer = f"{ratio:.2f}x" if ratio is not None else "—"
            headline.append(f"V {V} B {B}: {peer}" + (f", ours {om / bound:.2f}x the bound" if bound and om else ""))
    if headline:
        lines += ["", "Headline (end to end, torch / ours" + (", and ours / bound" if bounds else "") + "): "
                  + "; ".join(headline) + "."]
    for V, (c, params) in sorted(extra["coma"].items(), reverse=True):
        lines += ["", f"COMA at V {V}: {c['levels']} down-samplings by {c['factor']} (vertices "
                  f"{' -> '.join(map(str, c['vertices']))}), filters {c['filters']}, K {c['K']}, latent {c['latent']}, "
                  f"{params} parameters, SGD lr {c['lr']} momentum {c['momentum']}"
                  + (f"; {c['levels_wanted']} levels wanted, not reachable: {c['fewer_levels_why']}"
                     if c["levels"] < c["levels_wanted"] else "") + "."]
    if extra["chosen"]:
        lines += ["", "COMA peer's sparse layout (torch_coma.py --sparse best: the faster of COO and CSR over 1 + 2 "
                  "trial steps in each run): " + "; ".join(
                      f"V {V} B {B}: {', '.join(v)}" for (V, B), v in sorted(extra["chosen"].items(), reverse=True)) + "."]
    if mem:
        lines += ["", "Peak resident memory of an end-to-end training step (fresh process; VmHWM reset after setup, "
                  "so it is the peak of the steps; floor = parameters + gradients + Adam m, v + the activations "
                  "the tape keeps for backward (node values and ChebConv Tcat buffers) + the batch):", "",
                  "| impl | V | B | parameters | peak RSS GB | floor GB (state + activations) | peak / floor |",
                  "|---|---|---|---|---|---|---|"]
        for m in sorted(mem, key=lambda m: (m["impl"], m["B"])):
            if m["impl"] == "meshgrad":
                fl = m["floor_bytes"]
                lines.append(f"| ours | {m['V']} | {m['B']} | {m['parameters']} | {gb(m['peak_rss_bytes'])} | "
                             f"{gb(fl)} ({gb(m['floor_state_bytes'])} + {gb(m['floor_activation_bytes'])}) | "
                             f"{m['peak_rss_bytes'] / fl:.2f} |")
            else:
                lines.append(f"| torch | {m['V']} | {m['B']} | {m.get('parameters', '?')} | "
                             f"{gb(m['peak_rss_bytes'])} | | |")
    return "\n".join(lines) + "\n"


def write_section(path, name, body):
    begin, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"
    try:
        old = open(path).read()
    except FileNotFoundError:
        old = "# Benchmark results\n\nEach section is written by the benchmark named in it; see bench/README.md.\n"
    block = f"{begin}\n{body}{end}"
    b, e = old.find(begin), old.find(end)
    new = old[:b] + block + old[e + len(end):] if 0 <= b < e else old + ("\n" if old.endswith("\n") else "\n\n") + block + "\n"
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(new)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def main():
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    data = load(sys.argv[1])
    body = table(*data)
    print(body)
    only_coma = data[3] and all(k[0] == "coma" for k in data[3])
    if "--no-write" not in sys.argv[3:]:
        write_section(sys.argv[2], "compare-coma" if only_coma else "compare", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
