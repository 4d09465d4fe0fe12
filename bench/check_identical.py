#!/usr/bin/env python3
"""Checks that a change leaves the tools' results as they were.

  python3 bench/check_identical.py save DIR [--build build] [--real ../shared/real]
      runs the tools on a fixed set of inputs and keeps their outputs under DIR;
  python3 bench/check_identical.py compare DIR [--build build] [--real ../shared/real]
      runs them again (into a temporary folder) and compares with DIR.

The runs: pcl_subsym_detect on the facade at 25k, 100k and 400k points, the facade at
0.2 % and 0.5 % noise (Poisson resampling), the mullion windows (several groups), the
keyboard at 400k and at 100k (the finer-radius fallback), the seeded mode on the facade, NUIST area 6 (a real scan) and a LAS
copy of the 100k facade (labels.las); pcl_subsym_denoise and pcl_subsym_complete on the
noisy and holed facades from those results. A restructuring that is meant to change no
output passes when, for every run:
  - every data file (labels.pcd, labels.las, the applications' clouds) is byte-identical;
  - report.json (and every other JSON output, e.g. the seeded mode's graph) is
    byte-identical once its "timings_s" block is taken out; if only the number formatting
    differs (the same values, read back as doubles, e.g. "3" against "3.0"), the check
    says so and still passes, because the contract is the values.
labels.ply is compared as well, but its difference is reported only as a note: it holds
colours, which are a matter of display.
Exit status 0 when everything matches, 1 otherwise.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# (name, scene, points, noise, extra synth arguments)
SCENES = [
    ("facade_25k", "facade", 25000, 0.0, []),
    ("facade_100k", "facade", 100000, 0.0, []),
    ("facade_400k", "facade", 400000, 0.0, []),
    ("facade_100k_n02", "facade", 100000, 0.002, []),
    ("facade_100k_n05", "facade", 100000, 0.005, []),
    ("facade_100k_hole", "facade", 100000, 0.0, ["--hole", "0.4"]),
    ("mullions_100k", "mullions", 100000, 0.0, []),
    ("keyboard_400k", "keyboard", 400000, 0.0, []),
    # Below the fit's resolution: no group at the default radius, found by the finer fallback.
    ("keyboard_100k", "keyboard", 100000, 0.0, []),
]


def run(cmd, log):
    # Relative paths, run from the output folder: the reports name their input the same way
    # in the saved run and in the new one.
    with open(os.path.join(CWD[0], log), "w") as f:
        res = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=CWD[0])
    if res.returncode != 0:
        sys.exit("check_identical: %s failed (exit %d), see %s" % (" ".join(cmd), res.returncode, log))


CWD = [None]


def produce(out, build, real):
    """Runs every tool of the check into out/NAME/ (paths relative to out)."""
    os.makedirs(out, exist_ok=True)
    CWD[0] = out
    real = os.path.abspath(real)
    bin_dir = os.path.abspath(os.path.join(build, "bin"))
    tool = lambda name: os.path.join(bin_dir, name)
    inputs = "inputs"
    os.makedirs(os.path.join(out, inputs), exist_ok=True)
    for name, scene, points, noise, extra in SCENES:
        cloud = os.path.join(inputs, name + ".pcd")
        truth = os.path.join(inputs, name + "_truth")
        run([tool("pcl_subsym_synth"), "--scene", scene, "--points", str(points), "--noise", str(noise), "--seed", "1",
             "-o", cloud, "--truth", truth] + extra, os.path.join(inputs, name + ".log"))
        print("check_identical: detect", name, flush=True)
        run([tool("pcl_subsym_detect"), cloud, "-o", name], name + ".log")
    # The seeded mode, with the corners of two windows clicked.
    seeds = os.path.join(inputs, "facade_100k.seeds.txt")
    run([sys.executable, os.path.join(ROOT, "scripts", "seeds_from_truth.py"), os.path.join(inputs, "facade_100k_truth.pcd"),
         "-o", seeds], os.path.join(inputs, "seeds.log"))
    print("check_identical: detect --seeds facade_100k", flush=True)
    run([tool("pcl_subsym_detect"), os.path.join(inputs, "facade_100k.pcd"), "--seeds", seeds, "-o",
         "facade_100k_seeded"], "facade_100k_seeded.log")
    # LAS input: labels.las.
    las = os.path.join(inputs, "facade_100k.las")
    write_las(os.path.join(out, inputs, "facade_100k.pcd"), os.path.join(out, las))
    print("check_identical: detect facade_100k.las", flush=True)
    run([tool("pcl_subsym_detect"), las, "-o", "facade_100k_las"], "facade_100k_las.log")
    # A real scan.
    area6 = os.path.join(real, "nuist_facade_area6.pcd")
    if os.path.exists(area6):
        print("check_identical: detect nuist_facade_area6", flush=True)
        run([tool("pcl_subsym_detect"), area6, "-o", "nuist_facade_area6"],
            "nuist_facade_area6.log")
    else:
        print("check_identical: %s not found, the real scan is left out" % area6, flush=True)
    # The applications, from the saved detections.
    print("check_identical: denoise, complete", flush=True)
    apps = "apps"
    os.makedirs(os.path.join(out, apps), exist_ok=True)
    run([tool("pcl_subsym_denoise"), os.path.join(inputs, "facade_100k_n02.pcd"), "--result",
         "facade_100k_n02", "-o", os.path.join(apps, "denoised.pcd")], os.path.join(apps, "denoise.log"))
    run([tool("pcl_subsym_complete"), os.path.join(inputs, "facade_100k_hole.pcd"), "--result",
         "facade_100k_hole", "-o", os.path.join(apps, "completed.pcd")], os.path.join(apps, "complete.log"))


def write_las(pcd, las):
    """A LAS 1.2 point format 0 copy of an ascii or binary PointNormal PCD (positions only,
    scale 1e-4), written here so that the check does not depend on another tool."""
    import struct
    with open(pcd, "rb") as f:
        header = {}
        while True:
            line = f.readline().decode().strip()
            key, _, value = line.partition(" ")
            header[key] = value.split()
            if key == "DATA":
                break
        fields, sizes, counts = header["FIELDS"], [int(s) for s in header["SIZE"]], [int(c) for c in header.get("COUNT", ["1"] * len(header["FIELDS"]))]
        n = int(header["POINTS"][0])
        if header["DATA"][0] != "binary":
            sys.exit("check_identical: %s is not a binary PCD" % pcd)
        stride = sum(s * c for s, c in zip(sizes, counts))
        offsets, o = {}, 0
        for name, s, c in zip(fields, sizes, counts):
            offsets[name] = o
            o += s * c
        data = f.read(n * stride)
    pts = [struct.unpack_from("<fff", data, i * stride + offsets["x"]) for i in range(n)]
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    scale = 1e-4
    head = bytearray(227)
    head[0:4] = b"LASF"
    head[24], head[25] = 1, 2
    struct.pack_into("<H", head, 94, 227)
    struct.pack_into("<I", head, 96, 227)
    struct.pack_into("<I", head, 100, 0)
    head[104] = 0
    struct.pack_into("<H", head, 105, 20)
    struct.pack_into("<I", head, 107, n)
    struct.pack_into("<5I", head, 111, n, 0, 0, 0, 0)
    struct.pack_into("<3d", head, 131, scale, scale, scale)
    struct.pack_into("<3d", head, 155, 0.0, 0.0, 0.0)
    struct.pack_into("<6d", head, 179, hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])
    body = bytearray()
    for p in pts:
        body += struct.pack("<3iHBBbBH", *(int(round(c / scale)) for c in p), 0, 0x09, 1, 0, 0, 0)
    with open(las, "wb") as f:
        f.write(head)
        f.write(body)


def without_timings(text):
    value = json.loads(text)
    value.pop("timings_s", None)
    return value


def strip_timings_text(text):
    """The report's text without its "timings_s" block (which differs between any two runs)."""
    out, skip = [], False
    for line in text.splitlines():
        s = line.strip()
        if s.startswith('"timings_s"'):
            skip = not s.endswith("}") and not s.endswith("},")
            continue
        if skip:
            if s.startswith("}"):
                skip = False
            continue
        out.append(line.rstrip(","))
    return "\n".join(out)


def compare(saved, fresh):
    failures, notes = [], []
    for dirpath, _, files in os.walk(saved):
        rel = os.path.relpath(dirpath, saved)
        if rel.split(os.sep)[0] == "inputs":
            continue
        for name in sorted(files):
            a = os.path.join(dirpath, name)
            b = os.path.join(fresh, rel, name)
            what = os.path.normpath(os.path.join(rel, name))
            if name.endswith(".log") or name.startswith("."):
                continue
            if not os.path.exists(b):
                failures.append("%s: missing in the new run" % what)
                continue
            da, db = open(a, "rb").read(), open(b, "rb").read()
            if name.endswith(".json"):
                ta, tb = da.decode(), db.decode()
                if strip_timings_text(ta) == strip_timings_text(tb):
                    continue
                if without_timings(ta) == without_timings(tb):
                    notes.append("%s: the same values, formatted differently" % what)
                    continue
                failures.append("%s: values differ" % what)
            elif da != db:
                if name.endswith(".ply") and name.startswith("labels"):
                    notes.append("%s: differs (colours)" % what)
                else:
                    failures.append("%s: bytes differ" % what)
    return failures, notes


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["save", "compare"])
    ap.add_argument("dir")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--real", default=os.path.join(os.path.dirname(ROOT), "shared", "real"))
    ap.add_argument("--keep", action="store_true", help="compare: keep the new run's folder")
    a = ap.parse_args()
    a.dir = os.path.abspath(a.dir)
    if a.mode == "save":
        if os.path.exists(a.dir):
            shutil.rmtree(a.dir)
        produce(a.dir, a.build, a.real)
        print("check_identical: saved under", a.dir)
        return 0
    fresh = tempfile.mkdtemp(prefix="check_identical.")
    produce(fresh, a.build, a.real)
    failures, notes = compare(a.dir, fresh)
    for n in notes:
        print("note:", n)
    for f in failures:
        print("DIFFERENT:", f)
    if a.keep or failures:
        print("check_identical: the new run is in", fresh)
    else:
        shutil.rmtree(fresh)
    print("check_identical: %s" % ("identical" if not failures else "%d difference(s)" % len(failures)))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
