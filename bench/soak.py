#!/usr/bin/env python3
"""Soak: does a long `meshgrad train` stay flat? Not a test; a measurement (docs/reliability.md, "Soak").

Trains the end-to-end stage (every branch, the fusion net, all losses) on a small synthetic dataset for
--minutes, and records per epoch: the resident memory of the process (the largest VmRSS seen while the
epoch ran, sampled every 0.2 s), the wall seconds per step (the log's step_seconds) and the CPU seconds
per step of the process (user + system from /proc/PID/stat, which a busy machine inflates far less than
wall time). The verdict compares every epoch after the first with the first complete one: resident
memory may grow by at most 5 %, and so may the CPU time per step, taken as the median of the last
third of the epochs against the median of the first third after the first epoch (single epochs are
noisy on a shared machine; a leak or a slowdown is a trend).

    bench/soak.py [--minutes 20] [--threads 1] [--cli build/bin/meshgrad] [--work DIR] [--no-write]

Writes its table to the section "soak" of bench/RESULTS.md (replaced if present) unless --no-write.
Exit 0 when both stay within 5 %, 1 when one grows more, 2 on a usage error.
"""
import argparse, json, os, platform, signal, statistics, subprocess, sys, tempfile, time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TICKS = os.sysconf("SC_CLK_TCK")


def run(cmd):
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS  # utime, stime (fields 14 and 15 of stat)


def config(epochs):
    cfg = json.loads((ROOT / "configs" / "smoke.json").read_text())
    for stage, e in {"id": 1, "exp": 1, "fusion": 1, "e2e": epochs}.items():
        cfg["train"]["stages"][stage]["epochs"] = e
        cfg["train"]["stages"][stage]["every"] = 10**6  # one learning rate throughout: the step's work stays the same
    return cfg


def soak(a, work):
    data, prep, run_dir = work / "synth", work / "prep", work / "run"
    run([a.cli, "synth", "--out", str(data), "--identities", "16", "--expressions", "8", "--vertices", "2000",
         "--seed", "1", "--quiet", "--model", str(ROOT / "data" / "ict-face")])
    run([a.cli, "prepare", "--data", str(data), "--layout", "fwh", "--out", str(prep), "--augment", "200",
         "--seed", "1", "--quiet"])
    (work / "soak.json").write_text(json.dumps(config(100000), indent=2))
    env = dict(os.environ, OMP_NUM_THREADS=str(a.threads))
    p = subprocess.Popen([a.cli, "train", "--prep", str(prep), "--config", str(work / "soak.json"), "--out",
                          str(run_dir), "--seed", "1", "--quiet"], env=env, stdout=subprocess.DEVNULL)
    log = run_dir / "e2e" / "log.jsonl"
    epochs, peak, cpu_at_start, t_end = [], 0.0, None, time.time() + 60 * a.minutes
    try:
        while time.time() < t_end and p.poll() is None:
            peak = max(peak, rss_mb(p.pid))
            lines = log.read_text().splitlines() if log.exists() else []
            if cpu_at_start is None and log.parent.exists():
                cpu_at_start = cpu_seconds(p.pid)  # the e2e stage has begun
            while len(epochs) < len(lines):
                rec = json.loads(lines[len(epochs)])
                cpu = cpu_seconds(p.pid)
                prev = epochs[-1]["cpu_total"] if epochs else cpu_at_start
                epochs.append({"epoch": rec["epoch"], "steps": rec["steps"], "step_seconds": rec["step_seconds"],
                               "cpu_total": cpu, "rss_mb": peak})
                # CPU between two samples of the log belongs to the epoch just logged (to the sampling period).
                epochs[-1]["cpu_per_step"] = (cpu - prev) / max(1, rec["steps"] - (epochs[-2]["steps"] if len(epochs) > 1 else 0))
                peak = rss_mb(p.pid)
            time.sleep(0.2)
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=60)
    return epochs


def verdict(epochs):
    if len(epochs) < 4:
        return None
    base = epochs[1]
    later = epochs[2:]
    rss_growth = max(e["rss_mb"] for e in later) / base["rss_mb"] - 1
    third = max(1, len(epochs[1:]) // 3)
    first = statistics.median(e["cpu_per_step"] for e in epochs[1:1 + third])
    last = statistics.median(e["cpu_per_step"] for e in epochs[-third:])
    wall_first = statistics.median(e["step_seconds"] for e in epochs[1:1 + third])
    wall_last = statistics.median(e["step_seconds"] for e in epochs[-third:])
    return {"rss_growth": rss_growth, "cpu_step_growth": last / first - 1, "wall_step_growth": wall_last / wall_first - 1}


def section(a, epochs, v, seconds):
    cpu = platform.processor() or "unknown CPU"
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    rows = [f"| {e['epoch']} | {e['steps']} | {e['rss_mb']:.1f} | {e['step_seconds'] * 1e3:.2f} | {e['cpu_per_step'] * 1e3:.2f} |"
            for e in epochs]
    ok = v is not None and v["rss_growth"] <= 0.05 and v["cpu_step_growth"] <= 0.05
    text = [f"## Soak: `bench/soak.py --minutes {a.minutes} --threads {a.threads}`", "",
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {cpu} ({os.cpu_count()} logical cores), load average "
            f"{os.getloadavg()[0]:.1f} at the end. The e2e stage of configs/smoke.json on 16 x 8 synthetic meshes at 2000 "
            f"vertices (200 augmented identities), {len(epochs)} epochs in {seconds / 60:.1f} min.", ""]
    if v:
        text += [f"After the first epoch: resident memory {v['rss_growth'] * 100:+.2f} % (largest epoch against epoch 1), "
                 f"CPU per step {v['cpu_step_growth'] * 100:+.2f} % and wall per step {v['wall_step_growth'] * 100:+.2f} % "
                 f"(median of the last third against the first third). Verdict: {'flat' if ok else 'GROWS'} (limit 5 %).", ""]
    step = max(1, len(rows) // 40)
    text += ["| epoch | steps so far | peak RSS MB | wall ms / step | CPU ms / step |", "|---|---|---|---|---|"]
    text += rows[::step] + ([rows[-1]] if (len(rows) - 1) % step else [])
    return "\n".join(text) + "\n", ok


def write_section(path, text):
    begin, end = "<!-- bench:soak -->", "<!-- /bench:soak -->"
    old = path.read_text() if path.exists() else "# Benchmark results\n"
    block = f"{begin}\n{text}{end}"
    if begin in old and end in old:
        new = old[:old.index(begin)] + block + old[old.index(end) + len(end):]
    else:
        new = old.rstrip("\n") + "\n\n" + block + "\n"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(new)
    tmp.replace(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=20)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cli", default=str(ROOT / "build" / "bin" / "meshgrad"))
    ap.add_argument("--work", default=None, help="folder for the data and the run (default: a temporary one)")
    ap.add_argument("--no-write", action="store_true", help="print the section instead of writing RESULTS.md")
    a = ap.parse_args()
    if a.minutes <= 0 or a.threads < 1 or not Path(a.cli).exists():
        print(f"soak.py: need --minutes > 0, --threads >= 1 and an existing --cli (got {a.cli})", file=sys.stderr)
        return 2
    start = time.time()
    with tempfile.TemporaryDirectory(prefix="meshgrad-soak-") as tmp:
        work = Path(a.work) if a.work else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        epochs = soak(a, work)
    v = verdict(epochs)
    text, ok = section(a, epochs, v, time.time() - start)
    print(text)
    if not a.no_write:
        write_section(ROOT / "bench" / "RESULTS.md", text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
