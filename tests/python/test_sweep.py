"""The sweep's scripts (docs/evaluation.md, "Sweep"): scripts/sweep_table.py and
scripts/diagnose_eid.py on a tiny run trained and evaluated here (synth 14 x 5 at 300 vertices,
configs/smoke.json), and scripts/sweep.sh's refusal of a setting it does not know."""
import json
import os
import subprocess
import sys

import pytest

from conftest import SOURCE, cli


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A sweep folder with one setting, "demo", in the layout scripts/sweep.sh writes."""
    out = tmp_path_factory.mktemp("sweep")
    d = out / "demo"
    cli("synth", "--out", d / "synth", "--identities", 14, "--expressions", 5, "--vertices", 300, "--seed", 3, "--quiet")
    cli("prepare", "--data", d / "synth", "--layout", "fwh", "--out", d / "prep", "--test-identities", 3,
        "--augment", 8, "--quiet")
    cli("train", "--prep", d / "prep", "--config", SOURCE / "configs" / "smoke.json", "--out", d / "run", "--quiet")
    cli("eval", "--run", d / "run", "--prep", d / "prep", "--baselines", "bilinear,linear", "--out", d / "eval",
        "--quiet")
    return out


def script(name, *args):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, str(SOURCE / "scripts" / name), *map(str, args)],
                          capture_output=True, text=True, env=env)


def test_table_reports_every_method_and_a_verdict_that_follows_the_intervals(sweep):
    r = script("sweep_table.py", "--out", sweep, "demo")
    assert r.returncode == 0, r.stderr
    table = json.loads((sweep / "sweep.json").read_text())["settings"]
    assert [t["setting"] for t in table] == ["demo"] and table[0]["tuned_on"]
    metrics = json.loads((sweep / "demo" / "eval" / "metrics.json").read_text())
    rows = table[0]["methods"]
    assert list(rows) == ["Ours", "Bilinear (4 x 3)", "Linear composite (4 x 3)"]
    for m in metrics["methods"]:
        if m["label"] in rows:
            assert rows[m["label"]]["E_id"]["mean"] == m["authors"]["E_id"]["mean"]
    ours, others = rows["Ours"]["E_id"], [rows[k]["E_id"] for k in list(rows)[1:]]
    apart = all(ours["ci95"][1] < o["ci95"][0] for o in others)
    below = all(ours["mean"] < o["mean"] for o in others)
    assert table[0]["E_id_below_both"] == ("yes" if apart else "overlap" if below else "no")
    md = (sweep / "sweep.md").read_text()
    assert "tuned on" in md and md.count("| Ours |") == 1


def test_table_names_a_setting_without_an_eval(sweep):
    r = script("sweep_table.py", "--out", sweep, "demo", "e12")
    assert r.returncode != 0
    assert str(sweep / "e12" / "eval" / "metrics.json") in r.stderr


def test_diagnosis_reproduces_eval_and_covers_every_stage(sweep, tmp_path):
    d = sweep / "demo"
    r = script("diagnose_eid.py", "--run", d / "run", "--prep", d / "prep", "--eval", d / "eval",
               "--json", tmp_path / "eid.json")
    assert r.returncode == 0, r.stderr  # it refuses when its final E_id differs from metrics.json's
    result = json.loads((tmp_path / "eid.json").read_text())
    assert list(result["stages"]) == ["id", "fusion", "e2e", "final"]
    assert result["stages"]["e2e"]["E_id"] == result["stages"]["final"]["E_id"]  # final = e2e's best
    assert all(len(s["E_id"]) == 3 and min(s["E_id"]) > 0 for s in result["stages"].values())


def test_sweep_refuses_an_unknown_setting_before_building():
    r = subprocess.run(["bash", str(SOURCE / "scripts" / "sweep.sh"), "--settings", "demo bogus"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown setting 'bogus'" in r.stderr
