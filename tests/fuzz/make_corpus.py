#!/usr/bin/env python3
"""Writes the seed corpus tests/fuzz/corpus/<target>/ (small valid and invalid inputs).
Standard library only; rerun after changing it (the files are committed)."""
import json, os, struct

HERE = os.path.dirname(os.path.abspath(__file__))


def put(target, name, data):
    d = os.path.join(HERE, "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def npy(descr, shape, payload, version=1, fortran=False):
    h = "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (
        descr, "True" if fortran else "False", "(" + "".join("%d, " % s for s in shape).rstrip(" ") + ")")
    pre = 10 if version == 1 else 12
    h += " " * ((64 - (pre + len(h) + 1) % 64) % 64) + "\n"
    ln = struct.pack("<H", len(h)) if version == 1 else struct.pack("<I", len(h))
    return b"\x93NUMPY" + bytes([version, 0]) + ln + h.encode() + payload


def safetensors(tensors, metadata=None, declared=None):
    header, buf = {}, b""
    if metadata:
        header["__metadata__"] = metadata
    for name, (dtype, shape, data) in tensors.items():
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(buf), len(buf) + len(data)]}
        buf += data
    text = json.dumps(header).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    return struct.pack("<Q", declared if declared is not None else len(text)) + text + buf


f32 = lambda *v: struct.pack("<%df" % len(v), *v)
# .npy
put("npy", "f4_2x3.npy", npy("<f4", (2, 3), f32(1, 2, 3, 4, 5, 6)))
put("npy", "f8_3.npy", npy("<f8", (3,), struct.pack("<3d", 1, 2, 3)))
put("npy", "i8_2x3.npy", npy("<i8", (2, 3), struct.pack("<6q", *range(6))))
put("npy", "i4_scalar_v2.npy", npy("<i4", (), struct.pack("<i", 7), version=2))
put("npy", "truncated.npy", npy("<f4", (2, 3), f32(1, 2, 3)))
put("npy", "huge_shape.npy", npy("<f4", (10**15,), b""))
put("npy", "fortran.npy", npy("<f4", (2, 2), f32(1, 2, 3, 4), fortran=True))
put("npy", "big_endian.npy", npy(">f4", (1,), b"\0\0\0\0"))
put("npy", "bad_magic.npy", b"\x93NUMPZ\x01\x00\x10\x00{}")
# safetensors
st_ok = {"w": ("F32", [2, 2], f32(1, 2, 3, 4)), "adam.t/w": ("I64", [], struct.pack("<q", 3))}
put("safetensors", "ok.safetensors", safetensors(st_ok, {"format": "meshgrad-checkpoint-1", "step": "3"}))
put("safetensors", "empty_header.safetensors", safetensors({}))
put("safetensors", "truncated.safetensors", safetensors(st_ok)[:-5])
put("safetensors", "huge_header_len.safetensors", safetensors(st_ok, declared=10**15))
huge = json.dumps({"w": {"dtype": "F32", "shape": [10**15], "data_offsets": [0, 4 * 10**15]}}).encode()
put("safetensors", "huge_shape.safetensors", struct.pack("<Q", len(huge)) + huge)
put("safetensors", "bad_dtype.safetensors", safetensors({"w": ("Q7", [1], b"\0")}))
# config
demo = os.path.join(HERE, "..", "..", "configs", "demo.json")
if os.path.exists(demo):
    put("config", "demo.json", open(demo, "rb").read())
put("config", "empty.json", "{}")
put("config", "model.json", json.dumps({"model": {"features": "euclidean", "fusion": False, "latent_id": 4,
                                                   "enc_channels": [8, 4]},
                                         "train": {"stages": {"id": {"epochs": 2, "lr": 0.001}}}}))
put("config", "branch_vae.json", json.dumps({"model": {"variant": "branch_vae"}, "train": {"adam": {"beta1": 0.5}}}))
put("config", "unknown_key.json", json.dumps({"model": {"latent": 3}}))
put("config", "wrong_type.json", json.dumps({"train": {"seed": "one"}}))
put("config", "not_json.json", "{\"model\": [")
# meshes: the first byte selects the format, 0 OBJ, 1 PLY, 2 OFF (fuzz_mesh.cpp)
tet_v = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
tet_f = [(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)]
obj = "".join("v %g %g %g\n" % v for v in tet_v) + "".join("f %d %d %d\n" % tuple(i + 1 for i in f) for f in tet_f)
off = "OFF\n4 4 0\n" + "".join("%g %g %g\n" % v for v in tet_v) + "".join("3 %d %d %d\n" % f for f in tet_f)
ply_head = lambda fmt, extra="": ("ply\nformat %s 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                                  "property float z\n%selement face 4\nproperty list uchar int vertex_indices\n"
                                  "end_header\n" % (fmt, extra))
ply_ascii = ply_head("ascii") + "".join("%g %g %g\n" % v for v in tet_v) + "".join("3 %d %d %d\n" % f for f in tet_f)
ply_bin = ply_head("binary_little_endian", "property uchar red\nproperty uchar green\nproperty uchar blue\n").encode()
ply_bin += b"".join(struct.pack("<3f3B", *v, 200, 100, 50) for v in tet_v)
ply_bin += b"".join(struct.pack("<B3i", 3, *f) for f in tet_f)
quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 4/1\n"
put("mesh", "tet.obj", b"\0" + obj.encode())
put("mesh", "quad_vt.obj", b"\0" + quad.encode())
put("mesh", "tet_negative.obj", b"\0" + (obj.split("f ")[0] + "f -4 -2 -3\n").encode())
put("mesh", "truncated.obj", b"\0" + obj.encode()[:-4])
put("mesh", "range.obj", b"\0" + (obj + "f 1 2 9\n").encode())
put("mesh", "tet_ascii.ply", b"\1" + ply_ascii.encode())
put("mesh", "tet_colors.ply", b"\1" + ply_bin)
put("mesh", "truncated.ply", b"\1" + ply_bin[:-7])
put("mesh", "tet.off", b"\2" + off.encode())
put("mesh", "truncated.off", b"\2" + off.encode()[:-8])
# fwh: shape_1.obj of a tetrahedron dataset (fuzz_fwh.cpp)
put("fwh", "same.obj", obj)
put("fwh", "moved.obj", obj.replace("v 0 0 1", "v 0.1 0.2 1.3"))
put("fwh", "other_topology.obj", obj.replace("f 2 3 4", "f 2 4 3"))
put("fwh", "fewer_vertices.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
put("fwh", "nan.obj", obj.replace("v 1 0 0", "v nan 0 0"))
