#!/usr/bin/env python3
"""Write a SEEDS.txt for pcl_subsym_detect --seeds from a ground-truth cloud, the way a
user would click it: the corners of a few typical instances.

  python3 scripts/seeds_from_truth.py TRUTH.pcd -o SEEDS.txt [--examples N]
                                      [--class NAME] [--offset X Y Z]

TRUTH.pcd is pcl_subsym_synth's PREFIX.pcd (x y z instance tu tv tw) or a labelled real
scan's truth cloud (../shared/real/truth/*_truth.pcd, with a `class` field; --class picks
e.g. window or door through the JSON next to it). The examples are the N instances whose
point counts are nearest the median (of the class). Each example gets 4 clicks, its
corners in one frame shared by all instances: the template coordinates (tu, tv) when the
cloud has finite, varying ones, else the plane of all labelled points (its two principal
directions, the first made horizontal when the cloud's z is up). The k-th click of every
example is the same corner: the points of the instance extreme in the four diagonal
directions (lower left, lower right, upper right, upper left: a rectangle's corners) or
along the four axes (bottom, right, top, left: a rhombus's vertices), whichever span the
larger quadrilateral.
Same input, same bytes.
"""
import argparse
import json
import math
import os
import sys

from pcd_columns import PcdError, read_pcd_columns


def smallest_eigenvector(m):
    """Eigenvectors of a symmetric 3x3 matrix by Jacobi rotations, by ascending value."""
    a = [row[:] for row in m]
    v = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    for _ in range(50):
        off = max(abs(a[0][1]), abs(a[0][2]), abs(a[1][2]))
        if off < 1e-15:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if abs(a[p][q]) < 1e-300:
                continue
            theta = 0.5 * math.atan2(2 * a[p][q], a[q][q] - a[p][p])
            c, s = math.cos(theta), math.sin(theta)
            for k in range(3):
                akp, akq = a[k][p], a[k][q]
                a[k][p], a[k][q] = c * akp - s * akq, s * akp + c * akq
            for k in range(3):
                apk, aqk = a[p][k], a[q][k]
                a[p][k], a[q][k] = c * apk - s * aqk, s * apk + c * aqk
            for k in range(3):
                vkp, vkq = v[k][p], v[k][q]
                v[k][p], v[k][q] = c * vkp - s * vkq, s * vkp + c * vkq
    order = sorted(range(3), key=lambda i: a[i][i])
    return [[v[k][i] for k in range(3)] for i in order]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def unit(a):
    n = math.sqrt(dot(a, a))
    return [x / n for x in a]


def corners(idx, su, sv):
    """Four clicks on one instance, counter-clockwise from the lower left: the extreme
    points in the diagonal directions (a rectangle's corners) or along the axes (a
    rhombus's vertices), whichever quadrilateral is larger in (su, sv)."""
    def extremes(scores):
        return [max(idx, key=lambda i: (score(i), -i)) for score in scores]
    diagonal = extremes((lambda i: -(su[i] + sv[i]), lambda i: su[i] - sv[i], lambda i: su[i] + sv[i],
                         lambda i: sv[i] - su[i]))
    axes = extremes((lambda i: -sv[i], lambda i: su[i], lambda i: sv[i], lambda i: -su[i]))

    def area(q):
        pts = [(su[i], sv[i]) for i in q]
        return abs(sum(pts[k][0] * pts[(k + 1) % 4][1] - pts[(k + 1) % 4][0] * pts[k][1] for k in range(4))) / 2
    return diagonal if area(diagonal) >= area(axes) else axes


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("truth")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--examples", type=int, default=2)
    ap.add_argument("--class", dest="klass", default=None, help="real truth: class name (window, door, ...)")
    ap.add_argument("--offset", type=float, nargs=3, default=[0.0, 0.0, 0.0],
                    help="added to every click (to reach a georeferenced input's coordinates)")
    a = ap.parse_args()
    try:
        d = read_pcd_columns(a.truth)
    except PcdError as e:
        sys.exit(f"error: {e}")
    n = len(d["x"])
    inst = [int(i) for i in d["instance"]]
    keep = [i > 0 for i in inst]
    if a.klass is not None:
        meta_path = a.truth[:-4] + ".json"
        meta = json.load(open(meta_path))
        names = {v: int(k) for k, v in meta["classes"].items()}
        if a.klass not in names:
            sys.exit(f"error: {meta_path}: no class '{a.klass}' (has {', '.join(names)})")
        keep = [keep[i] and int(d["class"][i]) == names[a.klass] for i in range(n)]
    xyz = [(float(d["x"][i]), float(d["y"][i]), float(d["z"][i])) for i in range(n)]
    members = {}
    for i in range(n):
        if keep[i]:
            members.setdefault(inst[i], []).append(i)
    if len(members) < a.examples:
        sys.exit(f"error: {a.truth}: {len(members)} instances, fewer than --examples {a.examples}")
    sizes = sorted(len(m) for m in members.values())
    median = sizes[len(sizes) // 2]
    chosen = sorted(members, key=lambda t: (abs(len(members[t]) - median), t))[: a.examples]

    labelled = [i for i in range(n) if keep[i]]
    tu = [float(d["tu"][i]) for i in labelled] if "tu" in d else []
    tv = [float(d["tv"][i]) for i in labelled] if "tv" in d else []
    use_template = (tu and all(math.isfinite(x) for x in tu + tv) and max(tu) > min(tu) and max(tv) > min(tv))
    if use_template:
        u = {i: float(d["tu"][i]) for i in labelled}
        v = {i: float(d["tv"][i]) for i in labelled}
    else:
        c = [sum(xyz[i][k] for i in labelled) / len(labelled) for k in range(3)]
        cov = [[sum((xyz[i][r] - c[r]) * (xyz[i][s] - c[s]) for i in labelled) for s in range(3)] for r in range(3)]
        vecs = smallest_eigenvector(cov)
        normal = vecs[0]
        horizontal = cross([0.0, 0.0, 1.0], normal)
        if dot(horizontal, horizontal) < 1e-12:
            horizontal = vecs[2]
        horizontal = unit(horizontal)
        vertical = cross(normal, horizontal)
        if vertical[2] < 0:
            vertical, horizontal = [-x for x in vertical], [-x for x in horizontal]
        u = {i: dot([xyz[i][k] - c[k] for k in range(3)], horizontal) for i in labelled}
        v = {i: dot([xyz[i][k] - c[k] for k in range(3)], vertical) for i in labelled}
    lines = [f"# seeds from {os.path.basename(a.truth)}: corners of instances {', '.join(map(str, chosen))}",
             "# x y z instance"]
    for tag in chosen:
        idx = members[tag]
        u0, u1 = min(u[i] for i in idx), max(u[i] for i in idx)
        v0, v1 = min(v[i] for i in idx), max(v[i] for i in idx)
        su = {i: (u[i] - u0) / max(u1 - u0, 1e-12) for i in idx}
        sv = {i: (v[i] - v0) / max(v1 - v0, 1e-12) for i in idx}
        for best in corners(idx, su, sv):
            p = [xyz[best][k] + a.offset[k] for k in range(3)]
            lines.append(f"{p[0]:.6f} {p[1]:.6f} {p[2]:.6f} {tag}")
    with open(a.output, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
