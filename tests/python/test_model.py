"""meshgrad.TrainedModel against the CLI on a tiny run trained here (synth 14 x 5 at 300
vertices, prepare with 2 test identities and 8 augmented, train with configs/smoke.json)."""
import json

import numpy as np
import pytest

import meshgrad
from conftest import SOURCE, cli, diameter


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    cli("synth", "--out", d / "data", "--identities", 14, "--expressions", 5, "--vertices", 300, "--seed", 3, "--quiet")
    cli("prepare", "--data", d / "data", "--layout", "fwh", "--out", d / "prep", "--test-identities", 2,
        "--augment", 8, "--quiet")
    cli("train", "--prep", d / "prep", "--config", SOURCE / "configs" / "smoke.json", "--out", d / "run", "--quiet")
    return d


def mesh_path(run, i, j):
    return run / "data" / f"Tester_{i}" / "Blendshape" / f"shape_{j}.obj"


@pytest.fixture(scope="module")
def model(run):
    return meshgrad.TrainedModel(str(run / "run"))


def test_properties(model, run):
    assert model.n_vertices == 300 and model.latent_id == 4 and model.latent_exp == 3
    ref, _ = meshgrad.read_mesh(str(run / "run" / "reference.obj"))
    assert np.array_equal(model.reference, ref)
    assert model.faces.dtype == np.int32 and model.faces.shape[1] == 3
    assert model.config["model"]["latent_id"] == 4
    assert "TrainedModel(n_vertices=300" in repr(model)


def test_encode_equals_cli(model, run, tmp_path):
    meshes = []
    for i, j in [(13, 0), (13, 2), (14, 4), (1, 3)]:
        p = mesh_path(run, i, j)
        cli("encode", "--run", run / "run", "--mesh", p, "--out", tmp_path / "c.json")
        want = json.loads((tmp_path / "c.json").read_text())
        V, _ = meshgrad.read_mesh(str(p))
        z_id, z_exp = model.encode(V)
        assert z_id.dtype == np.float32 and z_id.shape == (4,) and z_exp.shape == (3,)
        # The same float32 codes, bit for bit (the JSON holds each float exactly).
        assert np.array_equal(z_id, np.float32(want["z_id"])), (p, z_id, want["z_id"])
        assert np.array_equal(z_exp, np.float32(want["z_exp"])), (p, z_exp, want["z_exp"])
        meshes.append(V)
    # Batched: one forward pass over the batch; equal to the single encodes up to float32 rounding.
    zb_id, zb_exp = model.encode(np.stack(meshes))
    assert zb_id.shape == (4, 4) and zb_exp.shape == (4, 3)
    for b, V in enumerate(meshes):
        zi, ze = model.encode(V)
        assert np.allclose(zb_id[b], zi, rtol=1e-5, atol=1e-5) and np.allclose(zb_exp[b], ze, rtol=1e-5, atol=1e-5)


def test_decode_transfer_interpolate_equal_cli(model, run, tmp_path):
    A, B = mesh_path(run, 13, 2), mesh_path(run, 14, 3)
    VA, _ = meshgrad.read_mesh(str(A))
    VB, _ = meshgrad.read_mesh(str(B))
    scale = diameter(VA)
    cli("encode", "--run", run / "run", "--mesh", A, "--out", tmp_path / "a.json")
    cli("decode", "--run", run / "run", "--codes", tmp_path / "a.json", "--out", tmp_path / "a.obj")
    want, _ = meshgrad.read_mesh(str(tmp_path / "a.obj"))
    z_id, z_exp = model.encode(VA)
    got = model.decode(z_id, z_exp)
    assert got.shape == (300, 3) and np.abs(got - want).max() <= 1e-12 * scale
    assert np.array_equal(model.decode(z_id.astype(np.float64), list(z_exp)), got)  # codes are converted to float32
    batch = model.decode(np.stack([z_id, z_id]), np.stack([z_exp, z_exp]))
    assert batch.shape == (2, 300, 3) and np.array_equal(batch[1], got)
    assert model.decode_identity(z_id, z_exp).shape == (300, 3)
    assert model.decode_expression(z_id, z_exp).shape == (300, 3)

    cli("transfer", "--run", run / "run", "--source", A, "--target", B, "--out", tmp_path / "t.obj")
    want, _ = meshgrad.read_mesh(str(tmp_path / "t.obj"))
    assert np.abs(model.transfer(VA, VB) - want).max() <= 1e-12 * scale

    cli("interpolate", "--run", run / "run", "--a", A, "--b", B, "--out", tmp_path / "interp", "--steps", 0.5)
    cells = model.interpolate(VA, VB, step=0.5)
    assert len(cells) == 9 and {(c["i"], c["j"]) for c in cells} == {(i, j) for i in range(3) for j in range(3)}
    for c in cells:
        want, _ = meshgrad.read_mesh(str(tmp_path / "interp" / f"id{c['i']}_exp{c['j']}.obj"))
        assert np.abs(c["V"] - want).max() <= 1e-12 * scale
        assert c["t_id"] == c["i"] * 0.5 and c["t_exp"] == c["j"] * 0.5


def test_errors(model, run, tmp_path):
    V, _ = meshgrad.read_mesh(str(mesh_path(run, 13, 0)))
    with pytest.raises(ValueError, match=r"TrainedModel.encode: V: shape \(299, 3\), expected \(300, 3\) or \(B, 300, 3\)"):
        model.encode(V[:299])
    with pytest.raises(ValueError, match=r"TrainedModel.decode: z_id has shape \(5,\), expected \(4,\) or \(B, 4\)"):
        model.decode(np.zeros(5), np.zeros(3))
    with pytest.raises(ValueError, match=r"TrainedModel.decode: z_exp has shape \(2, 3\), expected \(3,\) to go with z_id of shape \(4,\)"):
        model.decode(np.zeros(4), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"TrainedModel.transfer: target_V: shape \(10, 3\), expected \(300, 3\)"):
        model.transfer(V, V[:10])
    with pytest.raises(ValueError, match=r"step 0 is out of range \(expected 0 < step <= 1\)"):
        model.interpolate(V, V, step=0)
    missing = tmp_path / "no-run"
    r = cli("encode", "--run", missing, "--mesh", mesh_path(run, 13, 0), "--out", tmp_path / "c.json", ok=False)
    with pytest.raises(meshgrad.Error) as e:
        meshgrad.TrainedModel(str(missing))
    assert str(e.value) == r.stderr.strip().removeprefix("error: "), (str(e.value), r.stderr)
    with pytest.raises(meshgrad.Error, match=r"nope.safetensors"):
        meshgrad.TrainedModel(str(run / "run"), checkpoint="nope.safetensors")


def test_docs_example_runs(run, tmp_path, monkeypatch, capsys):
    """The 15-line example of docs/python.md, on the tiny run."""
    text = (SOURCE / "docs" / "python.md").read_text()
    code = text.split("<!-- example:", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) <= 16
    code = (code.replace('"RUN"', repr(str(run / "run")))
                .replace('"face.obj"', repr(str(mesh_path(run, 13, 0))))
                .replace('"smile.obj"', repr(str(mesh_path(run, 14, 3)))))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/python.md", "exec"), {})
    V, F = meshgrad.read_mesh(str(tmp_path / "edited.obj"))
    assert V.shape == (300, 3)
    assert float(capsys.readouterr().out) < 1e-3 * diameter(V)  # decode(encode(M)) is M
