#!/usr/bin/python3
"""Tiling benchmark: a synthetic street of 12 facades, detected whole and in tiles.

    /usr/bin/python3 bench/tiles_street.py [--build build] [--points 3000000]
        [--tile-size 16.5] [--workers 2] [--big-points 10000000] [-o bench/tiles_street.json]

1. pcl_subsym_synth --scene street (random sampling, seed 1);
2. pcl_subsym_detect on the whole street: wall time, peak RSS, score;
3. pcl_subsym_tile (peak RSS), scripts/run_tiles.py on a LocalCluster, pcl_subsym_merge:
   wall times, peak RSS, the merged result's score, how many truth windows are matched
   by exactly one instance, how many predicted instances overlap the same window, groups;
4. pcl_subsym_tile on a street of --big-points points (the file several times the size
   of the first), to show that the tiler's memory does not grow with the input.

Peak RSS is per process (wait4's ru_maxrss; for run_tiles.py the largest child, which is
a pcl_subsym_detect). Scores come from pcl_subsym_bench_score (IoU >= 0.5).
"""
import argparse
import collections
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
from pcd_columns import read_pcd_columns  # noqa: E402


def split_windows(labels_pcd, truth_pcd):
    """Truth windows that more than one predicted instance covers (each at least a tenth of
    the window's points): a window cut into pieces, e.g. by tiles."""
    labels = read_pcd_columns(labels_pcd, ["label"])["label"]
    truth = read_pcd_columns(truth_pcd, ["instance"])["instance"]
    size = collections.Counter(t for t in truth if t > 0)
    inter = collections.Counter((t, l) for t, l in zip(truth, labels) if t > 0 and l > 0)
    pieces = collections.Counter(t for (t, l), n in inter.items() if n >= 0.1 * size[t])
    return sum(1 for t in size if pieces[t] > 1)


def peak_of(cmd):
    """Wall time and peak RSS (MiB) of one process, measured alone in a fresh python."""
    code = ("import os,subprocess,sys,time,resource;t=time.monotonic();"
            "p=subprocess.run(sys.argv[1:],stdout=subprocess.DEVNULL,stderr=subprocess.PIPE);"
            "w=time.monotonic()-t;"
            "print(p.returncode,w,resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss/1024.0);"
            "sys.stderr.write(p.stderr.decode()[-2000:])")
    p = subprocess.run([sys.executable, "-c", code] + cmd, capture_output=True, text=True)
    rc, wall, rss = p.stdout.split()
    if rc != "0":
        sys.exit("bench: %s failed (%s): %s" % (" ".join(cmd), rc, p.stderr.strip()))
    return float(wall), float(rss)


def score(bindir, outdir, truth):
    out = subprocess.run([os.path.join(bindir, "pcl_subsym_bench_score"), os.path.join(outdir, "labels.pcd"),
                          truth, "--report", os.path.join(outdir, "report.json")],
                         capture_output=True, text=True, check=True).stdout
    s = json.loads(out)
    return {k: s[k] for k in ("truth_instances", "predicted_instances", "true_positives", "precision", "recall",
                              "f1", "median_correspondence_error")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--points", type=int, default=3000000)
    ap.add_argument("--tile-size", type=float, default=16.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--big-points", type=int, default=10000000)
    ap.add_argument("--work", default=os.path.join(ROOT, "out", "tiles_street"))
    ap.add_argument("-o", "--output", default=os.path.join(ROOT, "bench", "tiles_street.json"))
    a = ap.parse_args()
    bindir = os.path.join(a.build, "bin")
    tool = lambda name: os.path.join(bindir, name)
    shutil.rmtree(a.work, ignore_errors=True)
    os.makedirs(a.work)
    w = lambda *p: os.path.join(a.work, *p)
    res = {"commit": subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                                    text=True).stdout.strip(),
           "date": time.strftime("%Y-%m-%d"), "cpus": os.cpu_count(), "machine": platform.processor() or platform.machine(),
           "points": a.points, "tile_size": a.tile_size, "workers": a.workers}

    print("bench: street of %d points" % a.points, file=sys.stderr)
    subprocess.run([tool("pcl_subsym_synth"), "--scene", "street", "--points", str(a.points), "--seed", "1",
                    "-o", w("street.pcd"), "--truth", w("street_truth")], check=True, stdout=subprocess.DEVNULL)

    print("bench: untiled detect", file=sys.stderr)
    wall, rss = peak_of([tool("pcl_subsym_detect"), w("street.pcd"), "-o", w("untiled")])
    res["untiled"] = {"wall_s": round(wall, 2), "peak_rss_mib": round(rss, 1),
                      "score": score(bindir, w("untiled"), w("street_truth")),
                      "windows_split": split_windows(w("untiled", "labels.pcd"), w("street_truth.pcd")),
                      "groups": len(json.load(open(w("untiled", "report.json")))["groups"])}

    print("bench: tile", file=sys.stderr)
    wall, rss = peak_of([tool("pcl_subsym_tile"), w("street.pcd"), "-o", w("T"), "--tile-size", str(a.tile_size)])
    manifest = json.load(open(w("T", "manifest.json")))
    res["tile"] = {"wall_s": round(wall, 2), "peak_rss_mib": round(rss, 1), "tiles": len(manifest["tiles"]),
                   "grid": manifest["grid"], "overlap": manifest["overlap"],
                   "tile_points": sum(t["num_points"] for t in manifest["tiles"])}

    print("bench: run_tiles.py with %d workers" % a.workers, file=sys.stderr)
    wall, rss = peak_of(["/usr/bin/python3", os.path.join(ROOT, "scripts", "run_tiles.py"), w("T"), "--workers",
                         str(a.workers), "--detect", tool("pcl_subsym_detect"), "--quiet"])
    detect_s = [json.load(open(w("T", "results", t["name"], "report.json")))["timings_s"]["total"]
                for t in manifest["tiles"] if os.path.exists(w("T", "results", t["name"], "report.json"))]
    res["run_tiles"] = {"wall_s": round(wall, 2), "peak_rss_mib": round(rss, 1),
                        "detect_s_per_tile": {"min": round(min(detect_s), 2), "max": round(max(detect_s), 2),
                                              "sum": round(sum(detect_s), 2)}}

    # One tile's cost, measured alone: the largest tile.
    largest = max(manifest["tiles"], key=lambda t: t["num_points"])
    wall, rss = peak_of([tool("pcl_subsym_detect"), w("T", largest["file"]), "-o", w("one_tile")])
    res["one_tile"] = {"name": largest["name"], "points": largest["num_points"], "wall_s": round(wall, 2),
                       "peak_rss_mib": round(rss, 1),
                       "s_per_million": round(wall / largest["num_points"] * 1e6, 2),
                       "mib_per_million": round(rss / largest["num_points"] * 1e6, 1)}

    print("bench: merge", file=sys.stderr)
    wall, rss = peak_of([tool("pcl_subsym_merge"), w("T"), "-o", w("merged")])
    report = json.load(open(w("merged", "report.json")))
    res["merge"] = {"wall_s": round(wall, 2), "peak_rss_mib": round(rss, 1), "groups": len(report["groups"]),
                    "instances_per_group": [len(g["instances"]) for g in report["groups"]],
                    "dimensions": [g["dimension"] for g in report["groups"]], "counts": report["merge"],
                    "score": score(bindir, w("merged"), w("street_truth")),
                    "windows_split": split_windows(w("merged", "labels.pcd"), w("street_truth.pcd"))}
    res["f1_difference"] = round(res["merge"]["score"]["f1"] - res["untiled"]["score"]["f1"], 4)

    if a.big_points:
        print("bench: tile a street of %d points (streaming memory)" % a.big_points, file=sys.stderr)
        subprocess.run([tool("pcl_subsym_synth"), "--scene", "street", "--points", str(a.big_points), "--seed", "2",
                        "-o", w("big.pcd"), "--truth", w("big_truth")], check=True, stdout=subprocess.DEVNULL)
        wall, rss = peak_of([tool("pcl_subsym_tile"), w("big.pcd"), "-o", w("Tbig"), "--tile-size", str(a.tile_size)])
        res["tile_big"] = {"points": a.big_points, "file_mib": round(os.path.getsize(w("big.pcd")) / 2**20, 1),
                           "wall_s": round(wall, 2), "peak_rss_mib": round(rss, 1),
                           "tiles": len(json.load(open(w("Tbig", "manifest.json")))["tiles"])}
        for f in ("big.pcd", "big_truth.pcd"):
            os.remove(w(f))
        shutil.rmtree(w("Tbig"))

    with open(a.output, "w") as f:
        json.dump(res, f, indent=2)
        f.write("\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
