#!/usr/bin/env python3
"""Regenerate the seed corpora of the fuzz harnesses, fuzz/corpus/<target>/.

    python3 fuzz/make_corpus.py            (from anywhere; rewrites fuzz/corpus/)

Valid inputs are small evenly spaced subsets (150 points) of the sample clouds in
sample_clouds/, written in every format the loaders read; hostile inputs are the
malformations a loader must reject without crashing or allocating what a header
claims. Every file stays below 20 KiB. Deterministic: the same files each run.
"""
import math
import os
import shutil
import struct

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "fuzz", "corpus")
SAMPLES = os.path.join(ROOT, "sample_clouds")
POINTS = 150
MAX_BYTES = 20 * 1024


def write(target, name, data):
    if isinstance(data, str):
        data = data.encode()
    assert len(data) <= MAX_BYTES, (target, name, len(data))
    d = os.path.join(OUT, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


# ---------------------------------------------------------------- sample points

def read_sample(name, count=POINTS):
    """count evenly spaced points (x y z nx ny nz) of a binary float PCD sample."""
    with open(os.path.join(SAMPLES, name), "rb") as f:
        raw = f.read()
    header = {}
    pos = 0
    while True:
        end = raw.index(b"\n", pos)
        line = raw[pos:end].decode().strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key] = vals
        if key == "DATA":
            break
    assert header["DATA"] == ["binary"] and set(header["TYPE"]) == {"F"}
    fields = header["FIELDS"]
    n = int(header["POINTS"][0])
    step = 4 * len(fields)
    idx = [fields.index(k) for k in ("x", "y", "z", "normal_x", "normal_y", "normal_z")]
    pts = []
    for i in range(count):
        off = pos + (i * n // count) * step
        rec = struct.unpack_from("<%df" % len(fields), raw, off)
        pts.append(tuple(rec[j] for j in idx))
    return pts


def grid_mesh(m=10):
    """An m x m bumpy height field: vertices (x y z) and triangles, for the mesh formats."""
    verts = [(i * 0.1, j * 0.1, 0.05 * math.sin(i) * math.cos(j)) for j in range(m) for i in range(m)]
    faces = []
    for j in range(m - 1):
        for i in range(m - 1):
            a = j * m + i
            faces.append((a, a + 1, a + m + 1))
            faces.append((a, a + m + 1, a + m))
    return verts, faces


def g(v):
    return "%.7g" % v


# ---------------------------------------------------------------- PCD

def pcd_header(fields, sizes, types, counts, width, height, data, points=None, extra=""):
    points = width * height if points is None else points
    return ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n" + extra +
            "FIELDS %s\nSIZE %s\nTYPE %s\nCOUNT %s\nWIDTH %d\nHEIGHT %d\nVIEWPOINT 0 0 0 1 0 0 0\n"
            "POINTS %s\nDATA %s\n" % (" ".join(fields), " ".join(map(str, sizes)), " ".join(types),
                                      " ".join(map(str, counts)), width, height, points, data))


def lzf_literal(data):
    """LZF stream of literal runs only (what PCL's decompressor reads; no back references)."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def make_pcd(clouds):
    xyzn = ["x", "y", "z", "normal_x", "normal_y", "normal_z"]
    for name, pts in clouds.items():
        body = b"".join(struct.pack("<6f", *p) for p in pts)
        write("pcd", name + "_binary.pcd", pcd_header(xyzn, [4] * 6, ["F"] * 6, [1] * 6, len(pts), 1, "binary").encode() + body)
        rows = "".join(" ".join(g(v) for v in p[:3]) + "\n" for p in pts)
        write("pcd", name + "_ascii_xyz.pcd", pcd_header(["x", "y", "z"], [4] * 3, ["F"] * 3, [1] * 3, len(pts), 1, "ascii") + rows)
        # binary_compressed stores the fields one after the other (x of all points, ...).
        soa = b"".join(struct.pack("<%df" % len(pts), *[p[k] for p in pts]) for k in range(6))
        comp = lzf_literal(soa)
        write("pcd", name + "_compressed.pcd", pcd_header(xyzn, [4] * 6, ["F"] * 6, [1] * 6, len(pts), 1,
                                                          "binary_compressed").encode() +
              struct.pack("<II", len(comp), len(soa)) + comp)
    pts = clouds["facade"]
    # Doubles and a colour, an organized 10 x 15 grid, int16 coordinates.
    body = b"".join(struct.pack("<3dI", *p[:3], 0x00ff8040) for p in pts)
    write("pcd", "double_rgb.pcd", pcd_header(["x", "y", "z", "rgb"], [8, 8, 8, 4], ["F", "F", "F", "U"], [1] * 4,
                                              len(pts), 1, "binary").encode() + body)
    body = b"".join(struct.pack("<3f", *p[:3]) for p in pts)
    write("pcd", "organized.pcd", pcd_header(["x", "y", "z"], [4] * 3, ["F"] * 3, [1] * 3, 10, 15, "binary").encode() + body)
    body = b"".join(struct.pack("<3h", *[int(v * 100) for v in p[:3]]) for p in pts)
    write("pcd", "int16.pcd", pcd_header(["x", "y", "z"], [2] * 3, ["I"] * 3, [1] * 3, len(pts), 1, "binary").encode() + body)
    # A field with COUNT 3 (a vector field) next to x y z.
    body = b"".join(struct.pack("<3f3f", *p[:3], 1, 2, 3) for p in pts[:60])
    write("pcd", "count3.pcd", pcd_header(["x", "y", "z", "v"], [4] * 4, ["F"] * 4, [1, 1, 1, 3], 60, 1, "binary").encode() + body)

    # Hostile headers.
    xyz = (["x", "y", "z"], [4] * 3, ["F"] * 3, [1] * 3)
    rows40 = "".join(" ".join(g(v) for v in p[:3]) + "\n" for p in pts[:40])
    write("pcd", "bad_points_huge.pcd", pcd_header(*xyz, 1, 1, "ascii", points="99999999999999999999999") + rows40)
    write("pcd", "bad_width_huge.pcd", pcd_header(*xyz, 1, 1, "ascii").replace("WIDTH 1", "WIDTH 99999999999999999999999") + rows40)
    write("pcd", "bad_count_2p62.pcd", pcd_header(["x", "y", "z"], [4] * 3, ["F"] * 3, [1, 1, 2 ** 62 + 1], 40, 1, "binary").encode()
          + b"\0" * 480)
    # points x point size wraps to 0 in 64 bits: 2^62 points of 3 x 4 bytes, nothing in the body.
    write("pcd", "bad_points_wrap.pcd", pcd_header(*xyz, 2 ** 62, 1, "binary", points=str(2 ** 62)).encode() + b"\0" * 16)
    write("pcd", "bad_wh_wrap.pcd", pcd_header(*xyz, 2 ** 32, 2 ** 32, "binary", points="0").encode())
    write("pcd", "bad_size_huge.pcd", pcd_header(["x", "y", "z"], [4, 4, 2 ** 40], ["F"] * 3, [1] * 3, 40, 1, "binary").encode()
          + b"\0" * 480)
    write("pcd", "comments_250.pcd", "".join("# comment %d\n" % i for i in range(250)) + pcd_header(*xyz, 40, 1, "ascii") + rows40)
    garbage = "".join(("%s nan 0x1p3 --1 1e99999\n" if i % 3 else "%s ,,, ;;\n") % i for i in range(40))
    write("pcd", "ascii_garbage.pcd", pcd_header(*xyz, 40, 1, "ascii") + garbage)
    write("pcd", "ascii_more_rows.pcd", pcd_header(*xyz, 25, 1, "ascii") + rows40)
    write("pcd", "ascii_fewer_rows.pcd", pcd_header(*xyz, 60, 1, "ascii") + rows40)
    write("pcd", "ascii_short_rows.pcd", pcd_header(*xyz, 40, 1, "ascii") + "".join("%d 1\n" % i for i in range(40)))
    write("pcd", "binary_truncated.pcd", pcd_header(*xyz, 40, 1, "binary").encode() + b"\0" * 100)
    write("pcd", "prose.pcd", "This is not a point cloud.\nDATA ascii\nFIELDS x\n")
    write("pcd", "fields_mismatch.pcd", pcd_header(["x", "y", "z"], [4, 4], ["F"] * 3, [1] * 3, 40, 1, "ascii") + rows40)
    write("pcd", "compressed_bad_sizes.pcd", pcd_header(*xyz, 40, 1, "binary_compressed").encode()
          + struct.pack("<II", 0xfffffff0, 480) + b"\x1f" + b"\0" * 64)
    write("pcd", "compressed_backref.pcd", pcd_header(*xyz, 40, 1, "binary_compressed").encode()
          + struct.pack("<II", 8, 480) + b"\x00\x01\xe0\xff\xff\x20\x00\x00")
    write("pcd", "no_xyz.pcd", pcd_header(["a", "b", "c"], [4] * 3, ["F"] * 3, [1] * 3, 40, 1, "ascii") + rows40)
    write("pcd", "coincident.pcd", pcd_header(*xyz, 40, 1, "ascii") + "1 2 3\n" * 40)
    write("pcd", "inf_nan.pcd", pcd_header(*xyz, 40, 1, "ascii") + "".join(
        ("nan nan nan\n", "inf -inf 1\n", "3.4e38 -3.4e38 1\n", "1e-45 0 0\n")[i % 4] for i in range(40)))


# ---------------------------------------------------------------- PLY

def ply_header(fmt, vertex_count, vertex_props, face_count=None, face_prop="property list uchar int vertex_indices",
               extra=""):
    h = "ply\nformat %s 1.0\ncomment pcl_subsym fuzz corpus\n%selement vertex %s\n" % (fmt, extra, vertex_count)
    h += "".join("property %s\n" % p for p in vertex_props)
    if face_count is not None:
        h += "element face %s\n%s\n" % (face_count, face_prop)
    return h + "end_header\n"


def make_ply(clouds):
    xyzn = ["float x", "float y", "float z", "float nx", "float ny", "float nz"]
    for name, pts in clouds.items():
        write("ply", name + "_ascii.ply", ply_header("ascii", len(pts), xyzn) +
              "".join(" ".join(g(v) for v in p) + "\n" for p in pts))
        write("ply", name + "_binary_le.ply", ply_header("binary_little_endian", len(pts), xyzn).encode() +
              b"".join(struct.pack("<6f", *p) for p in pts))
    pts = clouds["keyboard"]
    write("ply", "binary_be_double.ply", ply_header("binary_big_endian", len(pts), ["double x", "double y", "double z"]).encode() +
          b"".join(struct.pack(">3d", *p[:3]) for p in pts))
    verts, faces = grid_mesh()
    write("ply", "mesh_ascii.ply", ply_header("ascii", len(verts), ["float x", "float y", "float z"], len(faces)) +
          "".join("%s %s %s\n" % tuple(g(v) for v in p) for p in verts) + "".join("3 %d %d %d\n" % f for f in faces))
    write("ply", "mesh_binary.ply", ply_header("binary_little_endian", len(verts), ["float x", "float y", "float z", "uchar red",
                                                                                   "uchar green", "uchar blue"], len(faces)).encode() +
          b"".join(struct.pack("<3f3B", *p, 200, 100, 50) for p in verts) +
          b"".join(struct.pack("<B3i", 3, *f) for f in faces))

    # Hostile headers. 2^62 vertices of 12 bytes: the product wraps to 0 in 64 bits.
    xyz = ["float x", "float y", "float z"]
    body40 = b"".join(struct.pack("<3f", *p[:3]) for p in pts[:40])
    write("ply", "bad_vertex_2p62.ply", ply_header("binary_little_endian", 2 ** 62, xyz).encode() + body40)
    write("ply", "bad_vertex_2p62_ascii.ply", ply_header("ascii", 2 ** 62, xyz) + "1 2 3\n" * 40)
    write("ply", "bad_vertex_huge.ply", ply_header("ascii", "99999999999999999999999", xyz) + "1 2 3\n" * 40)
    # A list property in the vertex element, with a count of 2^40 (ASCII) or 2^32 - 1.
    write("ply", "bad_vertex_list_ascii.ply", ply_header("ascii", 3, xyz + ["list uint float extra"]) +
          "1 2 3 1099511627776 1\n4 5 6 1 2\n7 8 9 0\n")
    write("ply", "bad_vertex_list_binary.ply", ply_header("binary_little_endian", 3, xyz + ["list uint float extra"]).encode() +
          struct.pack("<3fI", 1, 2, 3, 0xffffffff) + b"\0" * 24)
    write("ply", "bad_face_2p40.ply", ply_header("binary_little_endian", len(verts), xyz, 2 ** 40).encode() +
          b"".join(struct.pack("<3f", *p) for p in verts) + struct.pack("<B3i", 3, 0, 1, 2))
    write("ply", "bad_face_2p40_ascii.ply", ply_header("ascii", len(verts), xyz, 2 ** 40) +
          "".join("%s %s %s\n" % tuple(g(v) for v in p) for p in verts) + "3 0 1 2\n")
    write("ply", "bad_face_list_count.ply", ply_header("binary_little_endian", len(verts), xyz, 2,
                                                       "property list uint int vertex_indices").encode() +
          b"".join(struct.pack("<3f", *p) for p in verts) + struct.pack("<I3i", 0xfffffff0, 0, 1, 2))
    write("ply", "bad_face_index.ply", ply_header("ascii", len(verts), xyz, 3) +
          "".join("%s %s %s\n" % tuple(g(v) for v in p) for p in verts) + "3 0 1 999999\n3 -1 0 1\n3 0 1 2\n")
    write("ply", "fewer_vertices_declared.ply", ply_header("binary_little_endian", 25, xyz).encode() + body40)
    write("ply", "fewer_vertices_declared_ascii.ply", ply_header("ascii", 25, xyz, 1) +
          "".join("%s %s %s\n" % tuple(g(v) for v in p[:3]) for p in pts[:40]) + "3 0 1 2\n")
    write("ply", "more_vertices_declared.ply", ply_header("binary_little_endian", 60, xyz).encode() + body40)
    write("ply", "no_end_header.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n1\n2\n3\n")
    write("ply", "bad_type.ply", ply_header("ascii", 3, ["float128 x", "float y", "float z"]) + "1 2 3\n" * 3)
    write("ply", "bad_format.ply", ply_header("binary_middle_endian", 3, xyz) + "1 2 3\n" * 3)
    write("ply", "no_xyz.ply", ply_header("ascii", 40, ["float a", "float b", "float c"]) + "1 2 3\n" * 40)
    write("ply", "garbage_rows.ply", ply_header("ascii", 40, xyz) + "".join("x%d nan , 1e999\n" % i for i in range(40)))
    write("ply", "two_vertex_elements.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
          "property float z\nelement vertex 2\nproperty float x\nend_header\n1 2 3\n4 5 6\n7\n8\n")
    write("ply", "crlf.ply", ply_header("ascii", 40, xyz).replace("\n", "\r\n") +
          "".join("%s %s %s\r\n" % tuple(g(v) for v in p[:3]) for p in pts[:40]))


# ---------------------------------------------------------------- OBJ

def make_obj(clouds):
    verts, faces = grid_mesh()
    write("obj", "mesh.obj", "# pcl_subsym fuzz corpus\no grid\n" +
          "".join("v %s %s %s\n" % tuple(g(v) for v in p) for p in verts) +
          "".join("f %d %d %d\n" % tuple(i + 1 for i in f) for f in faces))
    write("obj", "mesh_vt_vn.obj", "".join("v %s %s %s\nvt 0.5 0.5\nvn 0 0 1\n" % tuple(g(v) for v in p) for p in verts) +
          "".join("f %d/%d/%d %d/%d/%d %d/%d/%d\n" % tuple(i + 1 for i in f for _ in range(3)) for f in faces[:60]) +
          "".join("f %d//%d %d//%d %d//%d\n" % tuple(i + 1 for i in f for _ in range(2)) for f in faces[60:]))
    write("obj", "mesh_negative.obj", "".join("v %s %s %s\n" % tuple(g(v) for v in p) for p in verts) +
          "f -1 -2 -3\nf -100 -99 -98\n")
    for name, pts in clouds.items():
        write("obj", name + "_points.obj", "".join("v %s %s %s\nvn %s %s %s\n" % tuple(g(v) for v in p) for p in pts))
    pts = clouds["facade"]
    v40 = "".join("v %s %s %s\n" % tuple(g(v) for v in p[:3]) for p in pts[:40])
    write("obj", "bad_face_words.obj", v40 + "f a b c\n")
    write("obj", "bad_face_huge.obj", v40 + "f 1 2 99999999999999999999\n")
    write("obj", "bad_face_beyond.obj", v40 + "f 1 2 41\nf 0 1 2\nf -41 1 2\n")
    write("obj", "bad_face_short.obj", v40 + "f 1\nf\nf 1 2\n")
    write("obj", "bad_face_slashes.obj", v40 + "f 1/ 2// 3///\nf /1 /2 /3\nf 1/2/3/4 2 3\n")
    write("obj", "bad_v_two.obj", "v 1 2\n" * 40 + "f 1 2 3\n")
    write("obj", "bad_v_words.obj", "v x y z\n" * 40)
    write("obj", "v_huge.obj", "".join("v 1e300 %d 1e-300\n" % i for i in range(40)) + "v nan inf -inf\n")
    write("obj", "vn_only.obj", "vn 0 0 1\n" * 40 + "f 1//1 2//2 3//3\n")
    write("obj", "mtllib.obj", "mtllib /nonexistent/none.mtl\nusemtl none\ng group\ns off\n" + v40)
    write("obj", "crlf.obj", v40.replace("\n", "\r\n") + "f 1 2 3\r\n")


# ---------------------------------------------------------------- XYZ

def make_xyz(clouds):
    for name, pts in clouds.items():
        write("xyz", name + ".xyz", "".join("%s %s %s\n" % tuple(g(v) for v in p[:3]) for p in pts))
        write("xyz", name + "_normals.xyz", "".join(" ".join(g(v) for v in p) + "\n" for p in pts))
    pts = clouds["keyboard"]
    write("xyz", "csv_header.xyz", "x,y,z,r,g,b\n" + "".join("%s,%s,%s,10,20,30\n" % tuple(g(v) for v in p[:3]) for p in pts))
    write("xyz", "pts_count.xyz", "%d\n" % len(pts) + "".join("%s;%s;%s;7\n" % tuple(g(v) for v in p[:3]) for p in pts))
    write("xyz", "comments_tabs.xyz", "# comment\n// another\n\n" + "".join("\t%s\t%s\t%s\r\n" % tuple(g(v) for v in p[:3])
                                                                          for p in pts))
    write("xyz", "empty_fields.xyz", "x,,y,z\n" + "".join("%s,,%s,%s\n" % tuple(g(v) for v in p[:3]) for p in pts[:60]))
    write("xyz", "huge_plus_small.xyz", "".join("%.17g %.17g %.17g\n" % (1e300 + p[0], 1e300 + p[1] * 1e290, p[2])
                                                for p in pts[:60]))
    write("xyz", "float_limits.xyz", "".join("%s %s %s\n" % (("1.5e38", "-1.5e38")[i % 2], ("-1.5e38", "1.5e38")[i // 2 % 2],
                                                             g(i * 1e36)) for i in range(60)))
    write("xyz", "beyond_float.xyz", "".join("%d 3.5e38 %d\n" % (i, i % 7) for i in range(60)))
    write("xyz", "denormal.xyz", "".join("%de-320 %de-320 %de-321\n" % (i, i % 7, i % 5) for i in range(60)))
    write("xyz", "nan_inf.xyz", "".join(("nan 1 2\n", "1 inf 2\n", "%d %d %d\n" % (i, i % 5, i % 3))[i % 3] for i in range(90)))
    write("xyz", "hex_numbers.xyz", "".join("0x%x 0x1p%d %d\n" % (i, i % 9, i % 4) for i in range(60)))
    write("xyz", "garbage_row.xyz", "".join("%d %d %d\n" % (i, i % 5, i % 3) for i in range(30)) + "1 2 three\n")
    write("xyz", "short_row.xyz", "".join("%d %d %d\n" % (i, i % 5, i % 3) for i in range(30)) + "1 2\n")
    write("xyz", "six_columns_not_unit.xyz", "".join("%d %d %d 0 0 %d\n" % (i, i % 5, i % 3, i) for i in range(60)))
    write("xyz", "one_number.xyz", "60\n")
    write("xyz", "long_line.xyz", "1 2 3 " + "4 " * 9000 + "\n")


# ---------------------------------------------------------------- config

def make_config():
    write("config", "readme_example.json", '{ "curvature": { "radius_spacing": 5 }, "general": { "seed": 7 } }\n')
    write("config", "many_groups.json", """{
  "general": { "seed": 3, "threads": 1 },
  "normals": { "k": 12, "recompute": true },
  "poisson": { "depth": 0, "cell_spacing": 1.6 },
  "curvature": { "radius_spacing": 3.1 },
  "creases": { "threshold": 0, "hysteresis": 0.5, "tracing": false, "borders": true },
  "graph": { "min_edge_length_radii": 2, "corner_angle_deg": 60 },
  "matching": { "rounds": 50, "max_work": 4e6, "min_overlap": 0.6 },
  "subspace": { "max_dimension": -1, "sigma": 0.01 },
  "dense": { "grid_resolution": 12, "regularization": 1e-6 },
  "seeds": { "refine": false },
  "denoise": { "local": true },
  "complete": { "map_grid_cells": 8 }
}
""")
    write("config", "empty_object.json", "{}")
    write("config", "unknown_group.json", '{ "nonsense": { "a": 1 } }')
    write("config", "unknown_key.json", '{ "general": { "speed": 1 } }')
    write("config", "wrong_types.json", '{ "general": { "seed": "7" }, "normals": { "recompute": 1 } }')
    write("config", "not_integer.json", '{ "general": { "seed": 1.5 } }')
    write("config", "out_of_range.json", '{ "normals": { "k": 1e300 }, "subspace": { "sigma": -1e-320 } }')
    write("config", "huge_int.json", '{ "general": { "seed": 1e19, "threads": -2147483649 } }')
    write("config", "number_forms.json", '[0, -0, 1e999, -1e999, 1e-400, 123456789012345678901234567890, 0.1e+1, 1E2]')
    write("config", "bad_numbers.json", '[01, 1., .5, +1, 0x10, NaN, Infinity, 1e, -]')
    write("config", "strings.json", '["\\u0041\\u00e9\\u20ac\\ud83d\\ude00", "\\ud800", "\\udc00x", "\\/\\b\\f\\n\\r\\t\\"", "é"]')
    write("config", "bad_escape.json", '["\\x41", "\\u12", "tab\there", "nul\x00"]')
    write("config", "duplicate_keys.json", '{ "general": { "seed": 1, "seed": 2 }, "general": {} }')
    write("config", "deep_array_200.json", "[" * 200 + "]" * 200)
    write("config", "deep_array_300.json", "[" * 300 + "]" * 300)
    write("config", "deep_object_255.json", '{"a":' * 255 + "1" + "}" * 255)
    write("config", "deep_unclosed.json", "[{\"a\":" * 3000)
    write("config", "zeros.json", b"\0" * MAX_BYTES)
    write("config", "long_string.json", '{"general": {"' + "k" * 18000 + '": 1}}')
    write("config", "trailing.json", '{"general": {}} {}')
    write("config", "literals.json", '[true, false, null, tru, nul]')
    write("config", "bom.json", b"\xef\xbb\xbf{}")


# ---------------------------------------------------------------- seeds

def make_seeds():
    write("seeds", "valid.txt", "# two windows, corners in the same order\n"
          "0.9 2.0 0.1 w1\n1.7 2.0 0.1 w1\n1.7 3.2 0.1 w1\n0.9 3.2 0.1 w1\n\n"
          "3.9 2.0 0.1 w2\n4.7 2.0 0.1 w2   # a comment\n4.7 3.2 0.1 w2\n3.9 3.2 0.1 w2\n")
    write("seeds", "three_examples.txt", "".join("%d %d 0.5 e%d\n" % (k % 2, k // 2, e) for e in range(3) for k in range(3)))
    write("seeds", "crlf_tabs.txt", "1\t2\t3\ta\r\n4 5 6 a\r\n7 8 9 a\r\n1 2 3 b\r\n4 5 6 b\r\n7 8 9 b\r\n")
    write("seeds", "three_fields.txt", "1 2 3\n4 5 6 a\n")
    write("seeds", "five_fields.txt", "1 2 3 a b\n")
    write("seeds", "nan.txt", "nan 2 3 a\n")
    write("seeds", "overflow.txt", "1e999 2 3 a\n")
    write("seeds", "hex.txt", "0x1p3 2 3 a\n4 5 6 a\n7 8 9 a\n1 2 3 b\n4 5 6 b\n7 8 9 b\n")
    write("seeds", "one_example.txt", "1 2 3 a\n4 5 6 a\n7 8 9 a\n")
    write("seeds", "two_points.txt", "1 2 3 a\n4 5 6 a\n1 2 3 b\n4 5 6 b\n")
    write("seeds", "uneven.txt", "1 2 3 a\n4 5 6 a\n7 8 9 a\n1 2 3 b\n4 5 6 b\n7 8 9 b\n1 1 1 b\n")
    write("seeds", "hash_tag.txt", "1 2 3 #a\n")
    write("seeds", "empty.txt", "")
    write("seeds", "comments_only.txt", "# nothing\n   \n#\n")
    write("seeds", "binary.txt", bytes(range(256)) * 4)
    write("seeds", "many_tags.txt", "".join("%d 1 2 t%d\n" % (i, i) for i in range(500)))
    write("seeds", "denormal.txt", "1e-320 2 3 a\n4 5 6 a\n7 8 9 a\n1 2 3 b\n4 5 6 b\n7 8 9 b\n")


# ---------------------------------------------------------------- LAS

LAS_STD_LEN = {0: 20, 1: 28, 2: 26, 3: 34, 4: 57, 5: 63, 6: 30, 7: 36, 8: 38, 9: 59, 10: 67}


def las_record(fmt, xyz, i):
    X, Y, Z = xyz
    if fmt <= 5:
        rec = struct.pack("<3iHBBbBH", X, Y, Z, 100 + i, 0x09, 2, -5, 7, 3)
        if fmt in (1, 3, 4, 5):
            rec += struct.pack("<d", 1000.5 + i)
        if fmt in (2, 3, 5):
            rec += struct.pack("<3H", 65535, 32768, 0)
    else:
        rec = struct.pack("<3iHBBBBhHd", X, Y, Z, 100 + i, 0x11, 0x00, 6, 7, -300, 3, 1000.5 + i)
        if fmt in (7, 8, 10):
            rec += struct.pack("<3H", 65535, 32768, 0)
        if fmt in (8, 10):
            rec += struct.pack("<H", 1234)
    if fmt in (4, 5, 9, 10):
        rec += struct.pack("<BQIffff", 1, 0, 0, 0.0, 0.0, 0.0, 0.0)
    assert len(rec) == LAS_STD_LEN[fmt], (fmt, len(rec))
    return rec


def las_file(pts, fmt=0, minor=2, scale=(0.001, 0.001, 0.001), offset=(0.0, 0.0, 0.0), count=None, count64=None,
             header_size=None, offset_to_points=None, record_length=None, vlrs=b"", num_vlrs=0, extra_bytes=0,
             format_byte=None, major=1, body=None):
    natural = {0: 227, 1: 227, 2: 227, 3: 235, 4: 375}.get(minor, 375)
    hsize = natural if header_size is None else header_size  # what the header claims
    rec_len = LAS_STD_LEN.get(fmt, 20) + extra_bytes if record_length is None else record_length
    if body is None:
        # Hostile scales and offsets are written as they are; the records are quantised
        # with usable ones so they hold the sample's shape all the same.
        q = [s if math.isfinite(s) and s != 0 else 0.001 for s in scale]
        o = [v if math.isfinite(v) else 0.0 for v in offset]
        ints = [tuple(int(round((p[k] - o[k]) / q[k])) for k in range(3)) for p in pts]
        body = b"".join(las_record(fmt, q, i) + b"\xab" * extra_bytes for i, q in enumerate(ints))
    n = len(pts) if count is None else count
    lo = [min(p[k] for p in pts) if pts else 0 for k in range(3)]
    hi = [max(p[k] for p in pts) if pts else 0 for k in range(3)]
    h = b"LASF" + struct.pack("<HH", 0, 0) + b"\0" * 16 + struct.pack("<BB", major, minor)
    h += b"pcl_subsym fuzz".ljust(32, b"\0") + b"make_corpus.py".ljust(32, b"\0")
    off_pts = natural + len(vlrs) if offset_to_points is None else offset_to_points
    legacy = n if (fmt <= 5 and n < 2 ** 32) else 0
    h += struct.pack("<HHHIIBHI", 1, 2024, hsize, off_pts, num_vlrs, fmt if format_byte is None else format_byte, rec_len,
                     legacy)
    h += struct.pack("<5I", legacy, 0, 0, 0, 0)
    h += struct.pack("<3d", *scale) + struct.pack("<3d", *offset)
    h += struct.pack("<6d", hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])
    assert len(h) == 227
    if minor >= 3:
        h += struct.pack("<Q", 0)
    if minor >= 4:
        h += struct.pack("<QI", 0, 0) + struct.pack("<Q", n if count64 is None else count64) + struct.pack("<15Q", *([0] * 15))
    return h + vlrs + body


def make_las(clouds):
    pts = clouds["facade"]
    geo = [(p[0] + 500000.0, p[1] + 4100000.0, p[2] + 50.0) for p in pts[:100]]
    for fmt in range(11):
        minor = 2 if fmt <= 3 else (3 if fmt <= 5 else 4)
        write("las", "format%d_v1%d.las" % (fmt, minor), las_file(pts[:100], fmt, minor))
    write("las", "keyboard_v14_f6.las", las_file(clouds["keyboard"][:100], 6, 4))
    write("las", "v10_f1.las", las_file(pts[:100], 1, 0))
    write("las", "v14_f0.las", las_file(pts[:100], 0, 4))
    write("las", "georef.las", las_file(geo, 1, 2, offset=(500000.0, 4100000.0, 0.0), scale=(0.01, 0.01, 0.01)))
    vlr = struct.pack("<H", 0) + b"LASF_Projection".ljust(16, b"\0") + struct.pack("<HH", 34735, 8) + b"geokeys".ljust(32, b"\0")
    write("las", "with_vlr.las", las_file(pts[:100], 3, 2, vlrs=vlr + b"\0" * 8, num_vlrs=1))
    write("las", "extra_bytes.las", las_file(pts[:100], 6, 4, extra_bytes=6))
    write("las", "empty.las", las_file([], 6, 4))

    p40 = pts[:40]
    write("las", "bad_count_huge.las", las_file(p40, 0, 2, count=2 ** 32 - 1))
    write("las", "bad_count64_2p62.las", las_file(p40, 6, 4, count64=2 ** 62))
    write("las", "bad_count64_wrap.las", las_file(p40, 6, 4, count64=2 ** 64 // 30 + 1))
    write("las", "bad_legacy_vs_64.las", las_file(p40, 0, 4, count64=41))
    write("las", "bad_offset_beyond.las", las_file(p40, 0, 2, offset_to_points=0xfffffff0))
    write("las", "bad_offset_inside_header.las", las_file(p40, 0, 2, offset_to_points=100))
    write("las", "bad_header_small.las", las_file(p40, 0, 2, header_size=100))
    write("las", "bad_header_huge.las", las_file(p40, 0, 2, header_size=65535, offset_to_points=227))
    write("las", "bad_scale_zero.las", las_file(p40, 0, 2, scale=(0.0, 0.001, 0.001)))
    write("las", "bad_scale_nan.las", las_file(p40, 0, 2, scale=(0.001, float("nan"), 0.001)))
    write("las", "scale_huge.las", las_file(p40, 0, 2, scale=(1e300, 1e300, 1e300), body=b"".join(
        las_record(0, (2 ** 31 - 1, -2 ** 31, i), i) for i in range(40))))
    write("las", "bad_offset_inf.las", las_file(p40, 0, 2, offset=(float("inf"), 0.0, 0.0), body=b"\0" * 800))
    write("las", "bad_record_short.las", las_file(p40, 1, 2, record_length=12))
    write("las", "bad_record_zero.las", las_file(p40, 6, 4, record_length=0))
    write("las", "bad_record_huge.las", las_file(p40, 0, 2, record_length=65535))
    write("las", "bad_format_11.las", las_file(p40, 0, 2, format_byte=11))
    write("las", "bad_format_laszip.las", las_file(p40, 3, 2, format_byte=0x83))
    write("las", "bad_format6_in_v12.las", las_file(p40, 6, 2))
    write("las", "bad_version_19.las", las_file(p40, 0, 9))
    write("las", "bad_version_2.las", las_file(p40, 0, 2, major=2))
    write("las", "bad_vlr_count.las", las_file(p40, 0, 2, num_vlrs=0xffffffff))
    write("las", "truncated.las", las_file(p40, 3, 2)[:227 + 34 * 20 + 7])
    write("las", "header_only_cut.las", las_file(p40, 0, 2)[:150])
    write("las", "not_las.las", b"LASX" + b"\0" * 300)


# ---------------------------------------------------------------- main

def main():
    if os.path.isdir(OUT):
        shutil.rmtree(OUT)
    clouds = {"facade": read_sample("facade_clean.pcd"), "keyboard": read_sample("keyboard_clean.pcd")}
    make_pcd(clouds)
    make_ply(clouds)
    make_obj(clouds)
    make_xyz(clouds)
    make_config()
    make_seeds()
    make_las(clouds)
    for t in sorted(os.listdir(OUT)):
        files = os.listdir(os.path.join(OUT, t))
        print("%-7s %3d files, %6d bytes" % (t, len(files), sum(os.path.getsize(os.path.join(OUT, t, f)) for f in files)))


if __name__ == "__main__":
    main()
