#!/usr/bin/env python3
"""Crop PCDs to a box and write x y z normal_* rgb (rgb by a label cloud or an 'added' field).
usage: crop_rgb.py IN.pcd OUT.pcd --box x0 x1 y0 y1 z0 z1 [--labels labels.pcd] [--added]"""
import argparse, struct, sys

from pcd_columns import read_pcd_columns

def read(path):
    """(field names, rows as dicts) of a PCD file."""
    cols = read_pcd_columns(path)
    return list(cols), [dict(zip(cols, r)) for r in zip(*cols.values())]

def pack(r, g, b):
    return (r << 16) | (g << 8) | b

ap = argparse.ArgumentParser()
ap.add_argument("inp"); ap.add_argument("out")
ap.add_argument("--box", type=float, nargs=6, required=True)
ap.add_argument("--labels")
ap.add_argument("--added", action="store_true")
ap.add_argument("--anchor", type=float, nargs=9, help="two white points x y z x y z and their normal, for equal framing")
a = ap.parse_args()
fields, rows = read(a.inp)
labels = [r["label"] for r in read(a.labels)[1]] if a.labels else None
x0, x1, y0, y1, z0, z1 = a.box
out = []
for i, r in enumerate(rows):
    if not (x0 <= r["x"] <= x1 and y0 <= r["y"] <= y1 and z0 <= r["z"] <= z1):
        continue
    if a.added and r.get("added"):
        c = pack(230, 40, 30)
    elif labels is not None and i < len(labels) and labels[i] != 0:
        c = pack(40, 90, 200)
    else:
        c = pack(150, 150, 150)
    out.append((r["x"], r["y"], r["z"], r.get("normal_x", 0.0), r.get("normal_y", 0.0), r.get("normal_z", 1.0), c))
if a.anchor:
    v = a.anchor
    for p in (v[0:3], v[3:6]):
        out.append((p[0], p[1], p[2], v[6], v[7], v[8], pack(255, 255, 255)))
# added points last so they are not hidden by equal-depth input splats
head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z normal_x normal_y normal_z rgb\nSIZE 4 4 4 4 4 4 4\n"
        "TYPE F F F F F F U\nCOUNT 1 1 1 1 1 1 1\nWIDTH %d\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS %d\nDATA binary\n"
        % (len(out), len(out)))
with open(a.out, "wb") as f:
    f.write(head.encode())
    f.write(b"".join(struct.pack("<ffffffI", *o) for o in out))
print("%s: %d of %d points" % (a.out, len(out), len(rows)))
