"""bench/compare_table.py on synthetic JSON lines (no timing): the table pairs ours with the peer and
with the roofline bound of bench_roofline --bounds, and leaves the bound columns out without it."""
import importlib.util
import json
import pathlib

SOURCE = pathlib.Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("compare_table", SOURCE / "bench" / "compare_table.py")
compare_table = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_table)

HEAD = {"command": "bench/compare.sh --reps 2", "date": "2026-12-25T00:00Z", "cpu": "test CPU", "threads": 2,
        "reps": 2, "warmup": 1, "steps": 1}


def run(case, V, B, impl, rep, s):
    return {"impl": impl, "case": case, "V": V, "B": B, "threads": 2, "median_s": s, "rep": rep}


def lines(with_bounds):
    out = [HEAD, {"spin_check": 1.95, "before": "e2e V9409 B16"}, {"spin_check": 1.2, "before": "cheb V9409 B1"}]
    out += [run("e2e", 9409, 16, "meshgrad", 1, 2.0), run("e2e", 9409, 16, "torch", 1, 5.0),
            run("e2e", 9409, 16, "meshgrad", 2, 2.2), run("e2e", 9409, 16, "torch", 2, 4.4),
            run("cheb", 9409, 1, "meshgrad", 1, 0.01), run("cheb", 9409, 1, "meshgrad", 2, 0.03)]
    if with_bounds:
        out += [{"roofline_machine": True, "threads": 2, "reps": 1, "bound_spin": 1.9, "peak_gflops": 300.0,
                 "triad_gbs": 20.0},
                {"impl": "bound", "case": "e2e", "V": 9409, "B": 16, "bound_s": 1.6, "gemm_s": 1.5, "memory_s": 0.1},
                {"impl": "bound", "case": "cheb", "V": 9409, "B": 1, "bound_s": 0.004}]
    return out


def table(tmp_path, with_bounds):
    path = tmp_path / "results.jsonl"
    path.write_text("\n".join(json.dumps(j) for j in lines(with_bounds)) + "\nnot json\n")
    return compare_table.table(*compare_table.load(str(path)))


def test_the_bound_and_ours_over_it_sit_beside_the_peer_ratio(tmp_path):
    t = table(tmp_path, True)
    assert "| case | V | B | ours s/step | torch s/step | torch / ours | bound s/step | ours / bound | spin |" in t
    # ours = median(2.0, 2.2) = 2.1 s; paired ratios 2.5, 2.0 -> 2.25; 2.1 / 1.6 = 1.31
    assert "| end to end (all terms of L_total) | 9409 | 16 | 2.1 | 4.7 | 2.25 (2.00–2.50) | 1.6 | 1.31 | 1.95 |" in t
    # no peer: its columns are dashes; 0.02 / 0.004 = 5.00; the low spin is marked
    assert "| ChebConv 128->128 fwd+bwd | 9409 | 1 | 0.02 | — | — | 0.004 | 5.00 | 1.20 noisy |" in t
    assert "300.0 GFLOP/s" in t and "20.0 GB/s" in t
    assert "V 9409 B 16: 2.25x, ours 1.31x the bound" in t


def test_without_bounds_the_table_keeps_its_columns(tmp_path):
    t = table(tmp_path, False)
    assert "| case | V | B | ours s/step | torch s/step | torch / ours | spin |" in t
    assert "bound" not in t
    assert "| end to end (all terms of L_total) | 9409 | 16 | 2.1 | 4.7 | 2.25 (2.00–2.50) | 1.95 |" in t
