#!/usr/bin/env python3
"""Writes the bad-input corpus tests/data/bad/ (standard library only; the files are committed).
expected.json maps each file to the substring its reader's error must contain; bad_input_test.cpp
checks every entry (and that every file here has one)."""
import json, os, random, struct

HERE = os.path.dirname(os.path.abspath(__file__))


def put(name, data):
    p = os.path.join(HERE, name)
    os.makedirs(os.path.dirname(p), exist_ok=True)
    with open(p, "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


# A 2x2 grid of quads as 8 triangles: a clean open surface the defects below are made from.
grid_v = [(x, y, 0.0) for y in range(3) for x in range(3)]
grid_f = []
for y in range(2):
    for x in range(2):
        a = y * 3 + x
        grid_f += [(a, a + 1, a + 4), (a, a + 4, a + 3)]


def obj(v, f):
    return "".join("v %r %r %r\n" % p for p in v) + "".join("f %d %d %d\n" % tuple(i + 1 for i in t) for t in f)


good = obj(grid_v, grid_f)
put("truncated.obj", good[: good.rfind("f ") + 5])  # the last face line cut after its first index
put("index_range.obj", obj(grid_v, grid_f[:3] + [(0, 1, 41)] + grid_f[4:]))
put("nan_coordinate.obj", obj(grid_v[:4] + [(1.0, float("nan"), 0.0)] + grid_v[5:], grid_f))
put("inf_coordinate.off", "OFF\n9 8 0\n" + "".join("%r %r %r\n" % p for p in grid_v[:8]) + "inf 2 0\n"
    + "".join("3 %d %d %d\n" % t for t in grid_f))
put("zero_area.obj", obj(grid_v + [(0.5, 0.0, 0.0)], grid_f + [(0, 1, 9)]))  # 9 lies on edge 0-1
# A third triangle on the interior edge 0-4 (with an extra vertex below the plane).
put("nonmanifold_edge.obj", obj(grid_v + [(0.5, 0.5, -1.0)], grid_f + [(0, 4, 9)]))
put("no_faces.obj", "".join("v %r %r %r\n" % p for p in grid_v))
put("bad_index_token.obj", good + "f 1 2 x\n")
put("empty.obj", "")
put("empty.ply", "")
put("empty.off", "")
put("truncated.off", "OFF\n9 8 0\n" + "".join("%r %r %r\n" % p for p in grid_v) + "3 0 1 4\n")

ply_head = ("ply\nformat binary_little_endian 1.0\nelement vertex 9\nproperty float x\nproperty float y\n"
            "property float z\nelement face 8\nproperty list uchar int vertex_indices\nend_header\n").encode()
ply_body = b"".join(struct.pack("<3f", *p) for p in grid_v) + b"".join(struct.pack("<B3i", 3, *t) for t in grid_f)
put("truncated.ply", ply_head + ply_body[: 9 * 12 + 3 * 13 + 5])  # stops inside face 3
ascii_head = ply_head.replace(b"binary_little_endian", b"ascii")
put("truncated_ascii.ply", ascii_head + "".join("%r %r %r\n" % p for p in grid_v[:6]).encode())
put("index_range.ply", ascii_head + "".join("%r %r %r\n" % p for p in grid_v).encode()
    + "".join("3 %d %d %d\n" % t for t in grid_f[:7] + [(0, 1, 99)]).encode())
# fuzz_mesh oom-c5b6939b: "element vertex <80 bytes of 0x19>4" then a second "element vertex 4";
# OpenMesh's PLY header reader grew its element list past 1 GB on it.
put("fuzz_oom_header.ply", bytes.fromhex(
    "706c790a666f726d617420617363696920312e300a656c656d656e742076657274657820191919191919191919191919"
    "191919191919191919191919191919191919191919191919191919191919191919191919191919191919191919191919"
    "1919191919191919191919340a70726f706572747920666c6f617420780a70726f706572747920666c6f616974746c65"
    "5f656e6469616e20312e300a656c656d656e742076657274657820340a70726f70657274657420790a70726f70657274"
    "7920666c6f6176207a0a656c656d656e74206661636520340a70726f7065727479206c69737420756368617220696e74"
    "207665727465785f696e64696365730a656e645f6865616465720a30203020300a31203020300a30203120300a302030"
    "20310a332030203220310a332030203120330a332031203220330a3320302033203d0a"))
# fuzz_mesh crash-5fc901c7: an OFF vertex count of 6.7e101; long(6.7e101) is undefined behaviour (UBSan).
put("fuzz_off_count.off", bytes.fromhex(
    "4f46460a3636363636363636363636363636363636363636363636363636363636363636363636363636363636363636"
    "363636363636363636363636363636363636363636363636363636363636363636363636363636363636363636363636"
    "363636363636363636342034203420300000300a31203020300000000020303232323232323232323232323232323232"
    "323232323232323232323232323232323232323232323232323232323232323232323232323232323232323232323232"
    "323232323232323232323232323232323232323232323232320a30203030200e3300000046460a34203420300000300a"
    "3120302030000a312030300a3120300000300a31203020300000000020300a30203020300e3300000046460a34203420"
    "300000300a3120302030000a312030300a312030203000000000205c5c5c5c5c5c5c5c5c5cffffffff5cffff5cffffff"
    "ff"))

rng = random.Random(9)
garbage = bytes(rng.randrange(256) for _ in range(512))
for ext in ("obj", "ply", "off", "npy", "safetensors", "json"):
    put("garbage." + ext, garbage)
put("empty.npy", b"")
put("empty.safetensors", b"")
put("empty.json", b"")


def npy(descr, shape, payload):
    h = "{'descr': '%s', 'fortran_order': False, 'shape': (%s), }" % (descr, "".join("%d, " % s for s in shape))
    h += " " * ((64 - (10 + len(h) + 1) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode() + payload


put("huge_shape.npy", npy("<f4", (1000000, 1000000, 1000), b""))  # 10^15 elements
put("truncated.npy", npy("<f8", (100, 9), struct.pack("<10d", *range(10))))
put("big_endian.npy", npy(">f4", (2,), b"\0" * 8))
put("unknown_dtype.npy", npy("<c16", (1,), b"\0" * 16))


def st(header, payload=b"", declared=None):
    text = json.dumps(header).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    return struct.pack("<Q", len(text) if declared is None else declared) + text + payload


put("huge_shape.safetensors", st({"w": {"dtype": "F32", "shape": [1000000, 1000000, 1000],
                                       "data_offsets": [0, 4 * 10**15]}}))
put("huge_header.safetensors", st({}, declared=10**15))
w = struct.pack("<6f", *range(6))
put("truncated.safetensors", st({"w": {"dtype": "F32", "shape": [2, 3], "data_offsets": [0, 24]}}, w)[:-10])
put("shape_mismatch.safetensors", st({"w": {"dtype": "F32", "shape": [2, 4], "data_offsets": [0, 24]}}, w))

put("unknown_key.json", json.dumps({"model": {"latent_id": 8, "latnet_exp": 4}}, indent=2))
put("wrong_type.json", json.dumps({"train": {"stages": {"id": {"epochs": "ten"}}}}, indent=2))
put("bad_value.json", json.dumps({"train": {"adam": {"beta1": 1.5}}}, indent=2))
put("not_json.json", '{"model": {"latent_id": 8,}')
put("int_overflow.json", json.dumps({"model": {"hidden": 2**32 + 300}}, indent=2))  # would wrap to 300
put("huge_width.json", json.dumps({"model": {"enc_channels": [128, 1000000]}}, indent=2))
put("huge_epochs.json", json.dumps({"train": {"stages": {"id": {"epochs": 2**31}}}}, indent=2))

# User bytes quoted in a message come out as text (mg::printable): control bytes and malformed
# UTF-8 as \xNN, whatever the file held.
put("control_key.json", '{"model": {"\\u001b[31mlatent": 4}}')  # a terminal escape in a key name
# Fuzz round 6: a value with a DEL byte, which nlohmann's dump() leaves as it is, echoed by the
# "expected an integer, got ..." message.
put("control_value.json", b'{"train": {"seed": "\x7fne"}}')
put("binary_token.obj", good.encode() + b"f 1 2 \xff\xfe\x01\n")
put("binary_type.ply", ply_head.replace(b"property float x", b"property fl\xffoat x"))
h = b"{'descr': '<\xff\x07', 'fortran_order': False, 'shape': (1,), }"
h += b" " * ((64 - (10 + len(h) + 1) % 64) % 64) + b"\n"
put("binary_dtype.npy", b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h + b"\0" * 4)
put("control_name.safetensors", st({"\u0007w\u00e4": {"dtype": "F32", "shape": [2], "data_offsets": [0, 80]}}, w))

# Datasets in the FaceWareHouse layout (Tester_i/Blendshape/shape_j.obj).
put("fwh_wrong_vertex_count/Tester_1/Blendshape/shape_0.obj", good)
put("fwh_wrong_vertex_count/Tester_1/Blendshape/shape_1.obj", obj(grid_v[:6], grid_f[:4]))
put("fwh_missing_shape/Tester_1/Blendshape/shape_0.obj", good)
put("fwh_missing_shape/Tester_1/Blendshape/shape_1.obj", good)
put("fwh_missing_shape/Tester_2/Blendshape/shape_0.obj", good)
