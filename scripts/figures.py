#!/usr/bin/env python3
"""The README's figures: measured by one script, saved, and printed from what was saved.

  python3 scripts/figures.py run [--build build] [--only bench,generalisation,real,seeded]
      measures and saves:
        bench/results.json         bench/run_bench.py (per-stage times, peak memory, the
                                   features stage against PCL's, the Poisson stage)
        bench/generalisation.json  pcl_subsym_detect with default parameters on every
                                   synthetic family, sampling and seed of the matrix below,
                                   and on transformed copies (millimetres, rotated, a random
                                   subset of a denser scene), scored by pcl_subsym_bench_score
        bench/real.json            pcl_subsym_detect on every scan in ../shared/real (see its
                                   SOURCES.md), the NUIST facades scored against their
                                   authors' window and door labels at IoU >= 0.5 and >= 0.25;
                                   docs/real_<scan>.png drawn coloured by instance
        bench/seeded.json          pcl_subsym_detect --seeds (the semi-supervised mode) with
                                   the corners of two instances clicked from the truth by
                                   scripts/seeds_from_truth.py, on synthetic scenes (clean,
                                   0.5 % noise, other samplings and families) and the NUIST
                                   facades; per-stage times from the reports
      then prints the tables.
  python3 scripts/figures.py tables [--readme README.md]
      prints the README's tables (Markdown) from the saved JSON files only, or writes them
      into the README between its <!-- figures:bench|generalisation|real --> and
      <!-- /figures:... --> markers: the figures in the README are this output at the
      commit that saved the files (each file records its commit).

Every run's outputs stay under --out (default out/figures) for inspection.
"""
import argparse
import json
import math
import os
import random
import shutil
import struct
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The generalisation matrix: (scene, points, sampling, seeds, noise). Every family at the
# default sampling over five seeds, the other samplings on fewer, and the noise the
# quality targets name.
MATRIX = [
    ("facade", 100000, "random", [1, 2, 3, 4, 5], 0.0),
    ("facade", 100000, "grid", [1, 2], 0.0),
    ("facade", 100000, "scanline", [1, 2], 0.0),
    ("facade", 100000, "random", [1, 2], 0.002),
    ("facade", 300000, "random", [1], 0.0),
    ("facade", 300000, "grid", [1], 0.0),
    ("facade", 400000, "random", [1], 0.0),
    ("keyboard", 400000, "random", [1, 2], 0.0),
    ("keyboard", 400000, "grid", [1], 0.0),
    ("keyboard", 100000, "random", [1], 0.0),
    ("mullions", 100000, "random", [1, 2, 3], 0.0),
    ("mullions", 100000, "scanline", [1], 0.0),
    ("ornaments", 100000, "random", [1, 2, 3], 0.0),
    ("ornaments", 100000, "scanline", [1], 0.0),
]
# Transformed copies of one scene: the same groups and labels are expected.
TRANSFORMS = [("mm", 1000.0, 0.0), ("rotated", 1.0, 37.0), ("mm+rotated", 1000.0, 37.0)]
# The semi-supervised runs: (scene, points, sampling, seed, noise), and the real facades
# with the class whose instances are clicked.
SEEDED_MATRIX = [
    ("facade", 100000, "random", 1, 0.0), ("facade", 100000, "random", 2, 0.0),
    ("facade", 100000, "random", 1, 0.005), ("facade", 100000, "random", 2, 0.005),
    ("facade", 100000, "scanline", 1, 0.0), ("facade", 100000, "grid", 1, 0.0),
    ("keyboard", 100000, "random", 1, 0.0), ("keyboard", 100000, "random", 1, 0.005),
    ("mullions", 100000, "random", 1, 0.0), ("ornaments", 100000, "random", 1, 0.0),
]
SEEDED_REAL = [("nuist_facade_area6", "window"), ("nuist_street_1", "door"), ("nuist_street_3", "door")]
VIEWS = {"nuist_facade_area6": "y", "nuist_street_1": "x", "nuist_street_3": "x", "Lille_street_small": "x",
         "lucy_vtkdata_50k": "y"}


def git_commit():
    try:
        return subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


LAST_PEAK_RSS_MIB = [0.0]


def run(cmd, log=None):
    """Run cmd; returns its wall time (its peak resident memory, MiB, goes to
    LAST_PEAK_RSS_MIB[0]). Raises with its stderr on failure."""
    import tempfile
    # The child's peak memory through /usr/bin/time where it exists: Linux counts in a
    # child's ru_maxrss the peak of the process it was forked from (exec records the old
    # address space's high-water mark), so after this script has read a 400k-row cloud
    # every child's own wait4 figure was this script's ~390 MiB.
    timer = "/usr/bin/time" if os.access("/usr/bin/time", os.X_OK) else None
    start = time.monotonic()
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe, \
            tempfile.NamedTemporaryFile("r", suffix=".rss") as fm:
        argv = [str(c) for c in cmd]
        if timer:
            argv = [timer, "-f", "%M", "-o", fm.name] + argv
        proc = subprocess.Popen(argv, stdout=fo, stderr=fe, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.monotonic() - start
        LAST_PEAK_RSS_MIB[0] = usage.ru_maxrss / 1024.0
        if timer:
            try:
                LAST_PEAK_RSS_MIB[0] = float(open(fm.name).read().split()[-1]) / 1024.0
            except (ValueError, IndexError):
                pass
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read(), fe.read()
    if log:
        with open(log, "w") as f:
            f.write(out + err)
    if proc.returncode != 0:
        raise RuntimeError("%s failed (%d): %s" % (" ".join(map(str, cmd)), proc.returncode, err[-2000:]))
    return wall


# ----------------------------------------------------------------------------- PCD rows
def read_pcd(path):
    """(header lines, field names, struct format, rows) of a binary PCD of 4-byte fields."""
    with open(path, "rb") as f:
        header = []
        while True:
            line = f.readline().decode()
            header.append(line)
            if line.startswith("DATA"):
                break
        data = f.read()
    fields = next(l.split()[1:] for l in header if l.startswith("FIELDS"))
    types = next(l.split()[1:] for l in header if l.startswith("TYPE"))
    n = int(next(l.split()[1] for l in header if l.startswith("POINTS")))
    if "binary" not in header[-1]:
        raise RuntimeError("%s: only binary PCD is handled here" % path)
    fmt = "<" + "".join({"F": "f", "I": "i", "U": "I"}[t] for t in types)
    size = struct.calcsize(fmt)
    rows = [list(struct.unpack_from(fmt, data, i * size)) for i in range(n)]
    return header, fields, fmt, rows


def write_pcd(path, header, fmt, rows):
    out = []
    for line in header:
        if line.startswith("WIDTH"):
            line = "WIDTH %d\n" % len(rows)
        elif line.startswith("POINTS"):
            line = "POINTS %d\n" % len(rows)
        elif line.startswith("HEIGHT"):
            line = "HEIGHT 1\n"
        out.append(line)
    with open(path, "wb") as f:
        f.write("".join(out).encode())
        f.write(b"".join(struct.pack(fmt, *r) for r in rows))


def transform_rows(fields, rows, scale, angle_deg):
    """Scale positions by `scale` and rotate positions and normals by angle_deg about the
    axis (1, 2, 3)."""
    a = math.radians(angle_deg)
    k = [1 / math.sqrt(14), 2 / math.sqrt(14), 3 / math.sqrt(14)]
    c, s = math.cos(a), math.sin(a)
    R = [[c + k[0] * k[0] * (1 - c), k[0] * k[1] * (1 - c) - k[2] * s, k[0] * k[2] * (1 - c) + k[1] * s],
         [k[1] * k[0] * (1 - c) + k[2] * s, c + k[1] * k[1] * (1 - c), k[1] * k[2] * (1 - c) - k[0] * s],
         [k[2] * k[0] * (1 - c) - k[1] * s, k[2] * k[1] * (1 - c) + k[0] * s, c + k[2] * k[2] * (1 - c)]]

    def rot(v):
        return [sum(R[i][j] * v[j] for j in range(3)) for i in range(3)]

    ix = [fields.index(f) for f in ("x", "y", "z")]
    inrm = [fields.index(f) for f in ("normal_x", "normal_y", "normal_z")] if "normal_x" in fields else None
    for r in rows:
        p = rot([r[i] * scale for i in ix])
        for i, v in zip(ix, p):
            r[i] = v
        if inrm:
            nrm = rot([r[i] for i in inrm])
            for i, v in zip(inrm, nrm):
                r[i] = v


# ----------------------------------------------------------------------------- detection
def score(bindir, outdir, truth, iou=0.5, name="score.json", with_report=True):
    cmd = [os.path.join(bindir, "pcl_subsym_bench_score"), os.path.join(outdir, "labels.pcd"), truth,
           "--iou", repr(iou), "-o", os.path.join(outdir, name)]
    # The dimension check needs the scene's latent count: synthetic truth only.
    if with_report and os.path.exists(os.path.join(outdir, "report.json")):
        cmd += ["--report", os.path.join(outdir, "report.json")]
    run(cmd)
    with open(os.path.join(outdir, name)) as f:
        s = json.load(f)
    keep = ("truth_instances", "predicted_instances", "true_positives", "f1", "mean_best_iou",
            "median_correspondence_error", "p90_correspondence_error", "latent_dimension")
    return {k: s.get(k) for k in keep}


def detect(bindir, cloud, outdir, extra=()):
    wall = run([os.path.join(bindir, "pcl_subsym_detect"), cloud, "-o", outdir, "-v"] + list(extra),
               log=outdir + ".log")
    with open(os.path.join(outdir, "report.json")) as f:
        r = json.load(f)
    groups = r.get("groups", [])
    return {"wall_s": round(wall, 3), "total_s": r.get("timings_s", {}).get("total"),
            "dense_s": r.get("timings_s", {}).get("dense_correspondence"),
            "groups": len(groups), "instances": [len(g["instances"]) for g in groups],
            "dimensions": [g["dimension"] for g in groups], "resampled": r.get("resampled"),
            "noise_estimate": r.get("noise_estimate"), "num_points": r.get("num_points"),
            "timings_s": r.get("timings_s", {}), "seeded": r.get("seeded"),
            "peak_rss_mib": round(LAST_PEAK_RSS_MIB[0], 1)}


def synth(bindir, scene, points, sampling, seed, noise, prefix):
    run([os.path.join(bindir, "pcl_subsym_synth"), "--scene", scene, "--points", points, "--sampling", sampling,
         "--seed", seed, "--noise", repr(noise), "-o", prefix + ".pcd", "--truth", prefix + "_truth"])


def measure_generalisation(bindir, out, extra=()):
    runs = []

    def one(entry, cloud, truth):
        outdir = os.path.join(out, entry["name"])
        shutil.rmtree(outdir, ignore_errors=True)
        entry.update(detect(bindir, cloud, outdir, extra))
        entry["score"] = score(bindir, outdir, truth)
        runs.append(entry)
        s = entry["score"]
        print("%-40s F1 %.2f (%d of %d, %d predicted), %d groups, %.1f s" % (
            entry["name"], s["f1"], s["true_positives"], s["truth_instances"], s["predicted_instances"],
            entry["groups"], entry["wall_s"]), flush=True)

    for scene, points, sampling, seeds, noise in MATRIX:
        for seed in seeds:
            name = "%s_%dk_%s_s%d%s" % (scene, points // 1000, sampling, seed, "_n%g" % noise if noise else "")
            prefix = os.path.join(out, name)
            synth(bindir, scene, points, sampling, seed, noise, prefix)
            one({"name": name, "scene": scene, "points": points, "sampling": sampling, "seed": seed,
                 "noise": noise}, prefix + ".pcd", prefix + "_truth")
    # Transformed copies of facade 100k random seed 1, and a random subset of 400k rows.
    base = os.path.join(out, "facade_100k_random_s1")
    header, fields, fmt, rows = read_pcd(base + ".pcd")
    theader, tfields, tfmt, trows = read_pcd(base + "_truth.pcd")
    for tag, scale, angle in TRANSFORMS:
        name = "facade_100k_random_s1_" + tag
        prefix = os.path.join(out, name)
        r = [list(x) for x in rows]
        t = [list(x) for x in trows]
        transform_rows(fields, r, scale, angle)
        transform_rows(tfields, t, scale, angle)
        write_pcd(prefix + ".pcd", header, fmt, r)
        write_pcd(prefix + "_truth.pcd", theader, tfmt, t)
        with open(base + "_truth.json") as f:
            truth = json.load(f)
        for inst in truth["instances"]:
            inst["diagonal"] *= scale  # the instance's own diagonal: rotation leaves it
        with open(prefix + "_truth.json", "w") as f:
            json.dump(truth, f)
        one({"name": name, "scene": "facade", "points": 100000, "sampling": "random", "seed": 1, "noise": 0.0,
             "transform": tag}, prefix + ".pcd", prefix + "_truth")
    dense = os.path.join(out, "facade_400k_random_s1")
    header, fields, fmt, rows = read_pcd(dense + ".pcd")
    theader, tfields, tfmt, trows = read_pcd(dense + "_truth.pcd")
    pick = sorted(random.Random(1).sample(range(len(rows)), 100000))
    name = "facade_400k_random_s1_subset100k"
    prefix = os.path.join(out, name)
    write_pcd(prefix + ".pcd", header, fmt, [rows[i] for i in pick])
    write_pcd(prefix + "_truth.pcd", theader, tfmt, [trows[i] for i in pick])
    shutil.copy(dense + "_truth.json", prefix + "_truth.json")
    one({"name": name, "scene": "facade", "points": 100000, "sampling": "random", "seed": 1, "noise": 0.0,
         "transform": "random 100k subset of 400k"}, prefix + ".pcd", prefix + "_truth")
    return runs


def measure_real(bindir, out, real, names=None):
    runs = []
    os.makedirs(os.path.join(ROOT, "docs"), exist_ok=True)
    for f in sorted(os.listdir(real)):
        if not f.endswith((".pcd", ".ply")):
            continue
        name = os.path.splitext(f)[0]
        if names and name not in names:
            continue
        outdir = os.path.join(out, "real_" + name)
        shutil.rmtree(outdir, ignore_errors=True)
        entry = {"name": name}
        try:
            entry.update(detect(bindir, os.path.join(real, f), outdir))
        except RuntimeError as e:
            entry["error"] = str(e)[-300:]
            runs.append(entry)
            print("%-24s failed" % name, flush=True)
            continue
        truth = os.path.join(real, "truth", name + "_truth")
        if os.path.exists(truth + ".pcd"):
            entry["score"] = score(bindir, outdir, truth, 0.5, with_report=False)
            entry["score_iou025"] = score(bindir, outdir, truth, 0.25, "score_iou025.json", with_report=False)
        run([os.path.join(bindir, "pcl_subsym_render"), os.path.join(outdir, "labels.pcd"), "--color-by", "label",
             "--view", VIEWS.get(name, "z"), "--size", "640x480", "-o",
             os.path.join(ROOT, "docs", "real_%s.png" % name)])
        runs.append(entry)
        print("%-24s %d groups, instances %s, %.1f s" % (name, entry["groups"], entry["instances"], entry["wall_s"]),
              flush=True)
    return runs


def measure_seeded(bindir, out, real):
    runs = []
    seeds_script = os.path.join(ROOT, "scripts", "seeds_from_truth.py")

    def one(entry, cloud, truth_pcd, truth, klass=None, ious=(0.5,)):
        outdir = os.path.join(out, "seeded_" + entry["name"])
        shutil.rmtree(outdir, ignore_errors=True)
        seeds = outdir + "_seeds.txt"
        run([sys.executable, seeds_script, truth_pcd, "-o", seeds] + (["--class", klass] if klass else []))
        entry.update(detect(bindir, cloud, outdir, ["--seeds", seeds]))
        for iou in ious:
            entry["score" if iou == 0.5 else "score_iou025"] = score(
                bindir, outdir, truth, iou, "score.json" if iou == 0.5 else "score_iou025.json",
                with_report=klass is None)
        runs.append(entry)
        s = entry.get("score_iou025", entry.get("score"))
        print("%-40s F1 %.2f (%d of %d, %d predicted), %.1f s" % (
            entry["name"], s["f1"], s["true_positives"], s["truth_instances"], s["predicted_instances"],
            entry["wall_s"]), flush=True)

    for scene, points, sampling, seed, noise in SEEDED_MATRIX:
        name = "%s_%dk_%s_s%d%s" % (scene, points // 1000, sampling, seed, "_n%g" % noise if noise else "")
        prefix = os.path.join(out, "seeded_scene_" + name)
        synth(bindir, scene, points, sampling, seed, noise, prefix)
        one({"name": name, "scene": scene, "points": points, "sampling": sampling, "seed": seed, "noise": noise},
            prefix + ".pcd", prefix + "_truth.pcd", prefix + "_truth")
    if os.path.isdir(real):
        for name, klass in SEEDED_REAL:
            truth = os.path.join(real, "truth", name + "_truth")
            if not os.path.exists(truth + ".pcd"):
                continue
            one({"name": name, "scene": name, "clicked": klass}, os.path.join(real, name + ".pcd"), truth + ".pcd",
                truth, klass, ious=(0.5, 0.25))
    return runs


# ----------------------------------------------------------------------------- tables
def fmt_score(s):
    return "%d of %d, %d predicted (%.2f)" % (s["true_positives"], s["truth_instances"], s["predicted_instances"],
                                              s["f1"])


def pct(x):
    return "—" if x is None else "%.1f %%" % (100.0 * x)


def table_generalisation(doc):
    print("Generalisation (`bench/generalisation.json`, commit %s, %s): `pcl_subsym_detect` with default "
          "parameters, F1 at IoU ≥ 0.5 by `pcl_subsym_bench_score`.\n" % (doc["commit"], doc["date"][:10]))
    print("| scene | points | sampling | noise | seed | copy | found, predicted (F1) | groups: instances | "
          "dimension (latent) | correspondence median / p90 | time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for e in doc["runs"]:
        s = e["score"]
        dims = ", ".join(str(d) for d in e["dimensions"]) or "—"
        print("| %s | %dk | %s | %s | %d | %s | %s | %s | %s (%s) | %s / %s | %.1f s |" % (
            e["scene"], e["points"] // 1000, e["sampling"], "%.1f %%" % (100 * e["noise"]) if e["noise"] else "—",
            e["seed"], e.get("transform", "—"), fmt_score(s), ", ".join(str(i) for i in e["instances"]) or "—",
            dims, s.get("latent_dimension", "?"), pct(s.get("median_correspondence_error")),
            pct(s.get("p90_correspondence_error")), e["wall_s"]))
    print()


def table_real(doc):
    print("Real scans (`bench/real.json`, commit %s, %s): `pcl_subsym_detect` with default parameters; the "
          "NUIST facades scored against their authors' window and door labels.\n" % (doc["commit"], doc["date"][:10]))
    print("| scan | points | time | noise σ (file units) | resampled | groups | instances per group | "
          "dimensions | IoU ≥ 0.5: found, predicted (F1) | IoU ≥ 0.25 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for e in doc["runs"]:
        if "error" in e:
            print("| %s | failed: %s |" % (e["name"], e["error"].splitlines()[-1] if e["error"] else ""))
            continue
        print("| %s | %d | %.1f s | %.2g | %s | %d | %s | %s | %s | %s |" % (
            e["name"], e["num_points"], e["wall_s"], e["noise_estimate"] or 0.0, "yes" if e["resampled"] else "no",
            e["groups"], ", ".join(str(i) for i in e["instances"]) or "—",
            ", ".join(str(d) for d in e["dimensions"]) or "—",
            fmt_score(e["score"]) if "score" in e else "—",
            fmt_score(e["score_iou025"]) if "score_iou025" in e else "—"))
    print()


def table_bench(doc):
    runs = doc.get("runs", [])
    print("Benchmarks (`bench/results.json`, commit %s, %s).\n" % (doc.get("commit", "?"), doc.get("date", "?")[:10]))
    feats = [r for r in runs if r["tool"] == "pcl_subsym_bench_features"]
    pcl_cost = {}
    if feats:
        print("| points | curvature | creases | graph | features, all threads | features, 1 thread | "
              "PCL principal curvatures | PCL normals (OMP) | features / (PCL normals + curvatures) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in feats:
            pcl = r["pcl_principal_curvatures_s"] + r["pcl_normal_estimation_omp_s"]
            pcl_cost[r["points"]] = pcl
            print("| %dk | %.3f s | %.3f s | %.3f s | %.3f s | %.3f s | %.3f s | %.3f s | %.2f |" % (
                r["points"] // 1000, r["curvature_s"], r["creases_s"], r["graph_s"], r["features_s"],
                r["features_1thread_s"], r["pcl_principal_curvatures_s"], r["pcl_normal_estimation_omp_s"],
                r["features_s"] / pcl))
        print()
    det = [r for r in runs if r["tool"] == "pcl_subsym_detect"]
    if det:
        stages = []
        for r in det:
            for k in r.get("timings_s", {}):
                if k != "total" and k not in stages:
                    stages.append(k)
        print("| facade | " + " | ".join(s.replace("_", " ") for s in stages) +
              " | total | wall | peak RSS | total / (PCL normals + curvatures) | F1 |")
        print("|---|" + "---|" * (len(stages) + 5))
        for r in det:
            t = r.get("timings_s", {})
            label = "%dk" % (r["points"] // 1000) + (", noise %.1f %%" % (100 * r["noise"]) if r.get("noise") else "")
            pcl = pcl_cost.get(r["points"])
            print("| %s | %s | %.2f s | %.2f s | %.0f MiB | %s | %s |" % (
                label, " | ".join("%.3f" % t[k] if k in t else "—" for k in stages), t.get("total", 0.0),
                r["wall_s"], r["peak_rss_mib"], "%.1f" % (t["total"] / pcl) if pcl and "total" in t else "—",
                "%.2f" % r["score"]["f1"] if "score" in r else "—"))
        print()


def table_seeded(doc):
    print("Semi-supervised (`bench/seeded.json`, commit %s, %s): `pcl_subsym_detect --seeds` with default "
          "parameters, the four corners of two instances clicked from the truth (`scripts/seeds_from_truth.py`); "
          "F1 at IoU ≥ 0.5 (synthetic) and ≥ 0.25 (NUIST, whose labels are window parts).\n" % (
              doc["commit"], doc["date"][:10]))
    print("| scene | sampling | noise | seed | found, predicted (F1) | dimension (latent) | correspondence median | "
          "feature points | seeded graph | seeded matching | dense correspondence | total | peak RSS |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for e in doc["runs"]:
        s = e.get("score_iou025", e.get("score"))
        t = e.get("timings_s", {})
        seeded = e.get("seeded") or {}
        dims = ", ".join(str(d) for d in e["dimensions"]) or "—"
        print("| %s | %s | %s | %s | %s | %s (%s) | %s | %s | %.2f s | %.2f s | %.2f s | %.1f s | %s |" % (
            e["scene"] + (" (%dk)" % (e["points"] // 1000) if "points" in e else " (%s clicked)" % e.get("clicked")),
            e.get("sampling", "scan"), "%.1f %%" % (100 * e["noise"]) if e.get("noise") else "—",
            e.get("seed", "—"), fmt_score(s), dims, s.get("latent_dimension", "—") or "—",
            pct(s.get("median_correspondence_error")), seeded.get("feature_points", "—"), t.get("seeded_graph", 0.0),
            t.get("seeded_matching", 0.0), t.get("dense_correspondence", 0.0), t.get("total", 0.0),
            "%.0f MiB" % e["peak_rss_mib"] if e.get("peak_rss_mib") else "—"))
    print()


SECTIONS = (("bench", "results.json", table_bench), ("generalisation", "generalisation.json", table_generalisation),
            ("real", "real.json", table_real), ("seeded", "seeded.json", table_seeded))


def section_text(name, fn):
    """The Markdown fn prints for the saved file `name` (empty when it is missing)."""
    path = os.path.join(ROOT, "bench", name)
    if not os.path.exists(path):
        return ""
    import io
    from contextlib import redirect_stdout
    buf = io.StringIO()
    with open(path) as f, redirect_stdout(buf):
        fn(json.load(f))
    return buf.getvalue()


def tables(args):
    """Print the tables, or with --readme rewrite the README's blocks between
    <!-- figures:NAME --> and <!-- /figures:NAME --> with them."""
    readme = getattr(args, "readme", None)
    if not readme:
        for _, name, fn in SECTIONS:
            sys.stdout.write(section_text(name, fn))
        return
    with open(readme) as f:
        text = f.read()
    for key, name, fn in SECTIONS:
        begin, end = "<!-- figures:%s -->" % key, "<!-- /figures:%s -->" % key
        if begin not in text or end not in text:
            continue
        a = text.index(begin) + len(begin)
        b = text.index(end)
        text = text[:a] + "\n" + section_text(name, fn) + text[b:]
    with open(readme, "w") as f:
        f.write(text)


def save(name, runs):
    doc = {"commit": git_commit(), "date": time.strftime("%Y-%m-%dT%H:%M:%S"), "cpus": os.cpu_count(), "runs": runs}
    with open(os.path.join(ROOT, "bench", name), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def measure(args):
    bindir = os.path.abspath(os.path.join(args.build, "bin"))
    only = set(args.only.split(","))
    os.makedirs(args.out, exist_ok=True)
    if "bench" in only:
        subprocess.run([sys.executable, os.path.join(ROOT, "bench", "run_bench.py"), "--build", args.build,
                        "--out", os.path.join(ROOT, "bench", "results.json")], check=True)
        path = os.path.join(ROOT, "bench", "results.json")
        with open(path) as f:
            doc = json.load(f)
        doc["commit"] = git_commit()
        with open(path, "w") as f:
            json.dump(doc, f, indent=2)
            f.write("\n")
    if "generalisation" in only:
        if args.config:  # a trial of other parameters: saved beside the outputs, not as the README's figures
            runs = measure_generalisation(bindir, args.out, ["--config", os.path.abspath(args.config)])
            doc = {"commit": git_commit(), "date": time.strftime("%Y-%m-%dT%H:%M:%S"), "config": args.config, "runs": runs}
            with open(os.path.join(args.out, "generalisation.json"), "w") as f:
                json.dump(doc, f, indent=1)
            table_generalisation(doc)
        else:
            save("generalisation.json", measure_generalisation(bindir, args.out))
    if "real" in only and os.path.isdir(args.real):
        names = set(args.scans.split(",")) if args.scans else None
        runs = measure_real(bindir, args.out, args.real, names)
        if names:  # a partial run: print, keep the saved file
            table_real({"commit": git_commit(), "date": time.strftime("%Y-%m-%d"), "runs": runs})
        else:
            save("real.json", runs)
    if "seeded" in only:
        save("seeded.json", measure_seeded(bindir, args.out, args.real))
    tables(args)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    m = sub.add_parser("run", help="measure, save the JSON files, print the tables")
    m.add_argument("--build", default=os.path.join(ROOT, "build"))
    m.add_argument("--out", default=os.path.join(ROOT, "out", "figures"))
    m.add_argument("--real", default=os.path.join(os.path.dirname(ROOT), "shared", "real"))
    m.add_argument("--only", default="bench,generalisation,real,seeded")
    m.add_argument("--config", help="parameter overrides (JSON) for the generalisation runs; the results go to "
                   "OUT/generalisation.json and the saved figures stay as they are")
    m.add_argument("--scans", default="", help="real scans to run (names, comma separated; a partial run is "
                   "printed, not saved); default all")
    t = sub.add_parser("tables", help="print the tables from the saved JSON files")
    t.add_argument("--readme", help="rewrite this README's <!-- figures:NAME --> blocks instead of printing")
    args = ap.parse_args()
    if args.command == "run":
        measure(args)
    else:
        tables(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
