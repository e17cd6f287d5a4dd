#!/usr/bin/env python3
"""DR encoding of 100 meshes of 9409 vertices from Python against the C++ CLI (the module's aim: within 10 %).

    nice -n 19 python3 bench/python_encode.py [--reps 5] [--threads 2,1] [--build build]

The meshes: `meshgrad synth` at full ICT resolution, 10 identities x 10 expressions, as OBJ; the
reference is the first identity's neutral. Timed, each as one fresh process from its start to its
end (so the Python rows include starting the interpreter and importing numpy and meshgrad):
  cli       a shell loop of 100 `meshgrad dr encode --ref R --mesh M_i --out M_i.npy`
  py-same   one Python process doing the CLI's work per mesh: read R, DrReference(R), read M_i,
            encode, np.save (the same work as the CLI, file for file)
  py-once   one Python process: read R and build DrReference once, then per mesh read, encode, save
  py-batch  one Python process: read the 100 meshes, one batched encode (100, 9409, 3), one np.save
Each OMP_NUM_THREADS value gets a table. The repetitions interleave the variants; the medians and
ratios (variant / cli) go to the section "python_encode" of bench/RESULTS.md (replaced if present,
else appended).
"""
import argparse
import datetime
import os
import pathlib
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

PY_SAME = """
import sys, numpy as np, meshgrad
ref, meshes, out = sys.argv[1], sys.argv[2:-1], sys.argv[-1]
for i, m in enumerate(meshes):
    R = meshgrad.read_mesh(ref)
    dr = meshgrad.DrReference(*R)
    V, F = meshgrad.read_mesh(m)
    np.save(f"{out}/{i}.npy", dr.encode(V))
"""
PY_ONCE = """
import sys, numpy as np, meshgrad
ref, meshes, out = sys.argv[1], sys.argv[2:-1], sys.argv[-1]
dr = meshgrad.DrReference(*meshgrad.read_mesh(ref))
for i, m in enumerate(meshes):
    V, F = meshgrad.read_mesh(m)
    np.save(f"{out}/{i}.npy", dr.encode(V))
"""
PY_BATCH = """
import sys, numpy as np, meshgrad
ref, meshes, out = sys.argv[1], sys.argv[2:-1], sys.argv[-1]
dr = meshgrad.DrReference(*meshgrad.read_mesh(ref))
np.save(f"{out}/all.npy", dr.encode(np.stack([meshgrad.read_mesh(m)[0] for m in meshes])))
"""


PROBE = """
import sys, time, statistics, numpy as np, meshgrad
reps, ref, meshes = int(sys.argv[1]), sys.argv[2], sys.argv[3:]
dr = meshgrad.DrReference(*meshgrad.read_mesh(ref))
t = time.perf_counter()
stack = np.stack([meshgrad.read_mesh(m)[0] for m in meshes])
read = time.perf_counter() - t
enc = []
for _ in range(reps):
    t = time.perf_counter()
    dr.encode(stack)
    enc.append(time.perf_counter() - t)
print(statistics.median(enc), read)
"""


def timed(cmd, env):
    t = time.perf_counter()
    r = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL)
    if r.returncode != 0:
        sys.exit(f"python_encode.py: {cmd[0]} {cmd[1] if cmd[0] == 'bash' else ''} exited {r.returncode}")
    return time.perf_counter() - t


def lscpu():
    fields = {}
    for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
        k, _, v = line.partition(":")
        fields[k.strip()] = v.strip()
    return f"{fields.get('Model name', '?')}, {fields.get('CPU(s)', '?')} logical CPUs, {os.uname().sysname} {os.uname().release}"


def write_section(path, text):
    begin, end = "<!-- bench:python_encode -->", "<!-- /bench:python_encode -->"
    old = path.read_text()
    block = f"{begin}\n{text}{end}\n"
    if begin in old:
        new = re.sub(re.escape(begin) + ".*?" + re.escape(end) + "\n?", lambda _: block, old, flags=re.S)
    else:
        new = old.rstrip("\n") + "\n\n" + block
    path.write_text(new)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--build", default=str(ROOT / "build"))
    ap.add_argument("--threads", default="2,1", help="OMP_NUM_THREADS values, one table each (default 2,1)")
    ap.add_argument("--no-write", action="store_true", help="print the section instead of writing RESULTS.md")
    a = ap.parse_args()
    cli = pathlib.Path(a.build) / "bin" / "meshgrad"
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    threads = [t.strip() for t in a.threads.split(",")]
    lines = ["## Python module vs CLI: DR encode of 100 meshes (9409 vertices)", "",
             f"`bench/python_encode.py --reps {a.reps} --threads {a.threads}` at {rev}, "
             f"{datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, on {lscpu()}; "
             f"nice {os.nice(0)}. Meshes: `meshgrad synth --identities 10 --expressions 10` (full ICT resolution, "
             "OBJ), reference Tester_1/shape_0. Each time is one run from process start to end (Python: "
             "interpreter start and imports included); median of the repetitions (interleaved), range in "
             "brackets. One table per OMP_NUM_THREADS (CLI and Python alike).", ""]
    with tempfile.TemporaryDirectory(prefix="mg-pybench-") as tmp:
        tmp = pathlib.Path(tmp)
        # Snapshots of the binary and the module: the build folder may be rebuilt while this runs.
        shutil.copy2(cli, tmp / "meshgrad")
        shutil.copytree(pathlib.Path(a.build) / "python" / "meshgrad", tmp / "python" / "meshgrad")
        cli = tmp / "meshgrad"
        subprocess.run([cli, "synth", "--out", tmp / "data", "--identities", "10", "--expressions", "10", "--seed", "1",
                        "--quiet"], check=True)
        meshes = sorted(str(p) for p in (tmp / "data").glob("Tester_*/Blendshape/shape_*.obj"))
        assert len(meshes) == 100, len(meshes)
        ref = str(tmp / "data" / "Tester_1" / "Blendshape" / "shape_0.obj")
        for t in threads:
            lines += measure(a, cli, tmp, meshes, ref, t)
    lines += [f"Load average at the end (another engineer's jobs may share the 2 cores): `{open('/proc/loadavg').read().strip()}`", ""]
    text = "\n".join(lines)
    if not a.no_write:
        write_section(ROOT / "bench" / "RESULTS.md", text)
    print(text)


def measure(a, cli, tmp, meshes, ref, threads):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tmp / "python") + os.pathsep + env.get("PYTHONPATH", "")
    env["OMP_NUM_THREADS"] = threads
    for d in ("cli", "py"):
        shutil.rmtree(tmp / d, ignore_errors=True)
        (tmp / d).mkdir()
    loop = ('r=$1; o=$2; shift 2; i=0; for m in "$@"; do "$MG" dr encode --ref "$r" --mesh "$m" --out "$o/$i.npy" '
            '|| exit 1; i=$((i+1)); done')
    env_cli = dict(env, MG=str(cli))
    variants = {
        "cli": (["bash", "-c", loop, "loop", ref, str(tmp / "cli"), *meshes], env_cli),
        "py-same": ([sys.executable, "-c", PY_SAME, ref, *meshes, str(tmp / "py")], env),
        "py-once": ([sys.executable, "-c", PY_ONCE, ref, *meshes, str(tmp / "py")], env),
        "py-batch": ([sys.executable, "-c", PY_BATCH, ref, *meshes, str(tmp / "py")], env),
    }
    times = {k: [] for k in variants}
    timed(variants["cli"][0], env_cli)  # warm the page cache and the binaries
    timed(variants["py-once"][0], env)
    for r in range(a.reps):
        for k, (cmd, e) in variants.items():
            times[k].append(timed(cmd, e))
        print(f"threads {threads} rep {r + 1}: " + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in times.items()), file=sys.stderr)
    # The results agree: the Python DR of every mesh is the CLI's.
    import numpy as np
    allpy = np.load(tmp / "py" / "all.npy")
    worst = max(max(float(np.abs(np.load(tmp / "cli" / f"{i}.npy") - allpy[i]).max()),
                    float(np.abs(np.load(tmp / "cli" / f"{i}.npy") - np.load(tmp / "py" / f"{i}.npy")).max()))
                for i in range(100))
    assert worst <= 1e-12, worst
    # The encode alone and the reading alone, in a fresh process, on arrays in memory.
    probe = subprocess.run([sys.executable, "-c", PROBE, str(a.reps), ref, *meshes], check=True, env=env,
                           capture_output=True, text=True).stdout.split()
    enc, rd = float(probe[0]), float(probe[1])
    med = {k: statistics.median(v) for k, v in times.items()}
    names = {
        "cli": "C++ CLI: 100 processes of `meshgrad dr encode` (each reads R, builds the reference, reads M, encodes, writes .npy)",
        "py-same": "Python, the same work per mesh (read R, `DrReference(R)`, read M, `encode`, `np.save`), one process",
        "py-once": "Python, `DrReference` once, then per mesh read, `encode`, `np.save`",
        "py-batch": "Python, `DrReference` once, read all, one batched `encode` of (100, 9409, 3), one `np.save`",
    }
    lines = [f"OMP_NUM_THREADS={threads}; every Python DR equals the CLI's to {worst:.1e} (max abs):", "",
             "| variant | median s | range s | per mesh ms | ratio to CLI |", "|---|---|---|---|---|"]
    for k in variants:
        lines.append(f"| {names[k]} | {med[k]:.3f} | {min(times[k]):.3f}-{max(times[k]):.3f} | "
                     f"{1000 * med[k] / 100:.1f} | {med[k] / med['cli']:.3f} |")
    lines += ["", f"In memory, same threads: `DrReference.encode` of the (100, 9409, 3) array {1000 * enc / 100:.2f} ms "
              f"per mesh ({100 / enc:.0f} meshes/s, median); `read_mesh` of one OBJ {1000 * rd / 100:.1f} ms (a separate "
              "process after the rows above, so on a shared host not an exact split of them).", ""]
    return lines


if __name__ == "__main__":
    main()
