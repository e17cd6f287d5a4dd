"""meshgrad.read_mesh/write_mesh, DrReference and meshgrad.metrics against the C++ CLI on the
embedded ICT face (data/ict-face/neutral.obj, 9409 vertices), and their errors."""
import sys
import threading

import numpy as np
import pytest

import meshgrad
from conftest import NEUTRAL, cli, deformed, diameter, rotation


@pytest.fixture(scope="module")
def ref(ict):
    return meshgrad.DrReference(*ict)


def test_read_mesh_types(ict):
    V, F = ict
    assert V.shape == (9409, 3) and V.dtype == np.float64 and V.flags.c_contiguous
    assert F.shape[1] == 3 and F.dtype == np.int32 and F.min() == 0 and F.max() == 9408
    # The result is a view of the C++ result's buffer, which it owns (no copy on the way out).
    assert not V.flags.owndata and V.base is not None


def test_write_read_round_trip_is_exact(ict, tmp_path):
    V, F = ict
    for ext in ("obj", "off"):
        meshgrad.write_mesh(str(tmp_path / f"m.{ext}"), V, F.astype(np.int64))
        V2, F2 = meshgrad.read_mesh(str(tmp_path / f"m.{ext}"))
        assert np.array_equal(V, V2) and np.array_equal(F, F2)


@pytest.mark.parametrize("which", ["neutral", "deformed"])
def test_encode_decode_equal_cli(ict, ref, tmp_path, which):
    V, F = ict
    M = V if which == "neutral" else deformed(V)
    mesh = tmp_path / "m.obj"
    meshgrad.write_mesh(str(mesh), M, F)
    cli("dr", "encode", "--ref", NEUTRAL, "--mesh", mesh, "--out", tmp_path / "m.npy")
    dr_cli = np.load(tmp_path / "m.npy")
    dr = ref.encode(M)
    assert dr.shape == (9409, 9) and dr.dtype == np.float64
    assert np.abs(dr - dr_cli).max() <= 1e-12
    if which == "neutral":
        assert np.abs(dr).max() == 0.0  # the reference encodes to exactly 0
    else:
        assert np.abs(dr).max() > 1e-3
    for iterations in (0, 2):
        out = tmp_path / f"dec{iterations}.obj"
        cli("dr", "decode", "--ref", NEUTRAL, "--dr", tmp_path / "m.npy", "--out", out, "--iterations", iterations)
        V_cli, _ = meshgrad.read_mesh(str(out))
        V_py = ref.decode(dr_cli, iterations=iterations)
        assert V_py.shape == (9409, 3)
        assert np.abs(V_py - V_cli).max() <= 1e-12 * diameter(V)
    # decode(encode(M)) is M up to translation, within 1e-4 x diameter (docs/dr.md).
    back = ref.decode(dr)
    err = np.linalg.norm((back - back.mean(0)) - (M - M.mean(0)), axis=1).mean()
    assert err <= 1e-4 * diameter(V)


def test_batched_equals_single(ict, ref):
    V, _ = ict
    batch = np.stack([V, deformed(V), V @ rotation([0, 1, 0], 0.3).T])
    dr = ref.encode(batch)
    assert dr.shape == (3, 9409, 9)
    for b in range(3):
        assert np.array_equal(dr[b], ref.encode(batch[b]))
    back = ref.decode(dr)
    assert back.shape == (3, 9409, 3)
    for b in range(3):
        assert np.array_equal(back[b], ref.decode(dr[b]))


def test_input_dtypes_and_layouts(ict, ref):
    V, _ = ict
    M = deformed(V)
    want = ref.encode(M)
    assert np.array_equal(ref.encode(np.asfortranarray(M)), want)  # converted, same numbers
    assert np.array_equal(ref.encode(M.tolist()), want)
    assert np.abs(ref.encode(M.astype(np.float32)) - ref.encode(M.astype(np.float32).astype(np.float64))).max() == 0


def test_rigid_motion_round_trip(ict, ref):
    V, F = ict
    R = rotation([0.3, -1.0, 0.5], 1.1)
    t = np.array([12.0, -40.0, 7.5])
    M = V @ R.T + t
    dr = ref.encode(M)
    assert np.abs(dr[:, :6]).max() < 1e-9  # S = I: a rigid motion has no stretch
    back = ref.decode(dr)
    d = diameter(V)
    # decode puts the centroid at the reference's; up to that translation it is the moved mesh.
    assert np.abs((back - back.mean(0)) - (M - M.mean(0))).max() <= 1e-8 * d
    # The alignment eval uses recovers the motion.
    R2, t2 = meshgrad.metrics.rigid_align(V, M)
    assert np.abs(R2 - R).max() <= 1e-10 and np.abs(t2 - t).max() <= 1e-8 * d
    assert np.abs(meshgrad.metrics.align_to(back, M) - M).max() <= 1e-8 * d
    R3, t3, s3 = meshgrad.metrics.rigid_align(V, 1.5 * M, with_scale=True)
    assert abs(s3 - 1.5) < 1e-10 and np.abs(R3 - R).max() < 1e-10
    assert meshgrad.metrics.average_vertex_distance(M, M) == 0.0
    assert abs(meshgrad.metrics.average_vertex_distance(V, V + [3.0, 4.0, 0.0]) - 5.0) < 1e-12
    assert meshgrad.metrics.average_vertex_distance(V, V + [3.0, 4.0, 0.0], subset=[0, 5]) == pytest.approx(5.0)
    e, sigma = meshgrad.metrics.spatial_edge_difference(V, M, F)
    assert sigma.shape == (9409,) and e < 1e-12  # edge lengths are unchanged by a rigid motion
    e2, _ = meshgrad.metrics.spatial_edge_difference(V, deformed(V), F)
    assert e2 > 1e-3


def test_shape_errors_name_the_expected_shape(ict, ref):
    V, F = ict
    with pytest.raises(ValueError, match=r"DrReference.encode: V: shape \(10, 3\), expected \(9409, 3\) or \(B, 9409, 3\)"):
        ref.encode(V[:10])
    with pytest.raises(ValueError, match=r"shape \(9409, 9\), expected \(9409, 3\)"):
        ref.encode(np.zeros((9409, 9)))
    with pytest.raises(ValueError, match=r"DrReference.decode: dr: shape \(9409, 3\), expected \(9409, 9\) or \(B, 9409, 9\)"):
        ref.decode(V)
    with pytest.raises(ValueError, match=r"shape \(2, 2, 9409, 9\)"):
        ref.decode(np.zeros((2, 2, 9409, 9)))
    with pytest.raises(ValueError, match=r"iterations 101 is out of range \(expected 0..100\)"):
        ref.decode(np.zeros((9409, 9)), iterations=101)
    with pytest.raises(ValueError, match=r"expected a numeric array of shape \(9409, 3\) or \(B, 9409, 3\), got dtype <U"):
        ref.encode(np.array([["a", "b", "c"]]))
    with pytest.raises(ValueError, match=r"DrReference: F: expected an integer array of shape \(F, 3\) \(int32 or int64\), got dtype float64"):
        meshgrad.DrReference(V, F.astype(float))
    with pytest.raises(ValueError, match=r"write_mesh: V: shape \(9409, 2\), expected \(N, 3\)"):
        meshgrad.write_mesh("/tmp/never.obj", V[:, :2], F)
    with pytest.raises(ValueError, match=r"write_mesh: F: index -1 at face 0 is out of range"):
        meshgrad.write_mesh("/tmp/never.obj", V, -np.ones((1, 3), np.int32))
    with pytest.raises(ValueError, match=r"average_vertex_distance: V2: shape \(10, 3\), expected \(9409, 3\)"):
        meshgrad.metrics.average_vertex_distance(V, V[:10])
    with pytest.raises(ValueError, match=r"rigid_align: subset: expected None or a 1-D integer array"):
        meshgrad.metrics.rigid_align(V, V, subset=[[1, 2]])
    assert issubclass(meshgrad.UsageError, ValueError) and issubclass(meshgrad.Error, RuntimeError)


def test_errors_of_the_library_keep_their_messages(ict, ref, tmp_path):
    V, F = ict
    source = NEUTRAL.parents[2] / "tests" / "data" / "bad"
    for name in ("bad_index_token.obj", "garbage.obj", "empty.ply", "garbage.off"):
        r = cli("mesh", "info", source / name, ok=False)
        assert r.returncode == 1
        with pytest.raises(RuntimeError) as e:
            meshgrad.read_mesh(str(source / name))
        assert type(e.value) is meshgrad.Error
        assert str(e.value) in r.stderr, (name, str(e.value), r.stderr)  # the CLI's very message
        assert name in str(e.value)
    with pytest.raises(meshgrad.Error, match=r"/no/such/mesh.obj: cannot open"):
        meshgrad.read_mesh("/no/such/mesh.obj")
    with pytest.raises(meshgrad.Error, match=r"m.xyz: unknown mesh format '.xyz' \(expected .obj, .ply or .off\)"):
        meshgrad.write_mesh(str(tmp_path / "m.xyz"), V, F)
    bad = ref.encode(V)
    bad[5, 2] = np.nan
    with pytest.raises(meshgrad.Error, match=r"DrDecoder::decode: features contain NaN or Inf"):
        ref.decode(bad)
    with pytest.raises(meshgrad.Error):
        meshgrad.metrics.rigid_align(V[:2], V[:2])  # fewer than 3 points


def test_gil_is_released(ict, ref):
    """While a batched encode runs, another Python thread keeps running."""
    V, _ = ict
    batch = np.stack([deformed(V)] * 8)
    count, stop = [0], [False]

    def spin():
        while not stop[0]:
            count[0] += 1

    old = sys.getswitchinterval()
    sys.setswitchinterval(0.5)  # a thread holding the GIL keeps it for 0.5 s unless it releases it
    t = threading.Thread(target=spin)
    t.start()
    try:
        before = count[0]
        ref.encode(batch)
        during = count[0] - before
    finally:
        stop[0] = True
        t.join()
        sys.setswitchinterval(old)
    assert during > 1000, during
