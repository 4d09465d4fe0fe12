#!/usr/bin/env python3
"""pcl_subsym benchmark harness.

Makes synthetic scenes with pcl_subsym_synth at several sizes, runs the tools on them,
and writes one JSON with, per scene and size, the per-stage wall times the tools report
(`report.json` -> `timings_s`), the wall time of the whole process and its peak resident
memory (from wait4's rusage, per child process, so nothing else on the machine counts).

Also runs `pcl_subsym_bench_features` (bench/bench_features.cpp) when it is built: our
features stage against PCL's NormalEstimationOMP and PrincipalCurvaturesEstimation on
the same cloud and neighbourhood.

Every pcl_subsym_detect run is scored against the scene's ground truth with
`pcl_subsym_bench_score` (bench/bench_score.cpp, the scorer of tests/scoring/scorer.h)
when it is built: instance precision / recall / F1 at IoU >= 0.5, the median and 90th
percentile correspondence error (fractions of an instance's diagonal), and each group's
dimension against the scene's latent count; the run's entry gets them under "score".
Noisy scenes (--noise-levels, at --noise-points points, facade) are detected and scored
too (entries with "noise" > 0; timings recorded, features not benchmarked).

usage: bench/run_bench.py [--build build] [--sizes 25000,100000,400000]
                          [--scenes facade] [--out bench/results.json]
                          [--noise-levels 0.002,0.005] [--noise-points 100000]
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time


def run(cmd):
    """Run cmd for its side effects (making a scene); raises on failure."""
    proc = subprocess.run(cmd, capture_output=True)
    if proc.returncode != 0:
        raise RuntimeError("%s failed (%d): %s" % (" ".join(cmd), proc.returncode, proc.stderr.decode()))


def run_measured(cmd):
    """Like run, but fork/exec ourselves so wait4 gives this child's own peak RSS."""
    start = time.monotonic()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        pid = os.fork()
        if pid == 0:
            os.dup2(out.fileno(), 1)
            os.dup2(err.fileno(), 2)
            try:
                os.execv(cmd[0], cmd)
            finally:
                os._exit(127)
        _, status, usage = os.wait4(pid, 0)
        wall = time.monotonic() - start
        out.seek(0)
        err.seek(0)
        code = os.waitstatus_to_exitcode(status)
        if code != 0:
            raise RuntimeError("%s failed (%d): %s" % (" ".join(cmd), code, err.read().decode()))
        return wall, usage.ru_maxrss / 1024.0, out.read().decode()


SCORE_KEYS = ("truth_instances", "predicted_instances", "true_positives", "precision", "recall", "f1",
              "mean_best_iou", "median_correspondence_error", "p90_correspondence_error",
              "correspondence_samples", "correspondence_pairs", "latent_dimension", "dimension_correct")


def score_run(scorer, outdir, truth_prefix):
    """Score OUTDIR/labels.pcd against TRUTH_PREFIX with pcl_subsym_bench_score; returns the
    summary kept in results.json (the full per-instance score stays in OUTDIR/score.json)."""
    labels = os.path.join(outdir, "labels.pcd")
    cmd = [scorer, labels, truth_prefix, "-o", os.path.join(outdir, "score.json")]
    report = os.path.join(outdir, "report.json")
    if os.path.exists(report):
        cmd += ["--report", report]
    proc = subprocess.run(cmd, capture_output=True)
    if proc.returncode != 0:
        raise RuntimeError("%s failed (%d): %s" % (" ".join(cmd), proc.returncode, proc.stderr.decode()))
    full = json.loads(proc.stdout.decode())
    score = {k: full[k] for k in SCORE_KEYS if k in full}
    for k in ("precision", "recall", "f1", "mean_best_iou", "median_correspondence_error",
              "p90_correspondence_error"):
        if isinstance(score.get(k), float):
            score[k] = round(score[k], 6)
    if "groups" in full:
        score["groups"] = [{k: g[k] for k in ("id", "dimension", "num_instances", "true_positives")}
                           for g in full["groups"]]
    return score


def score_line(score):
    err = score.get("median_correspondence_error")
    return "F1 %.3f (P %.3f R %.3f, %d/%d found, %d predicted), mean best IoU %.3f, median corr. error %s" % (
        score["f1"], score["precision"], score["recall"], score["true_positives"], score["truth_instances"],
        score["predicted_instances"], score["mean_best_iou"], "n/a" if err is None else "%.4f" % err)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--sizes", default="25000,100000,400000")
    ap.add_argument("--scenes", default="facade")
    ap.add_argument("--out", default="bench/results.json")
    ap.add_argument("--seed", default="1")
    ap.add_argument("--noise-levels", default="0.002,0.005",
                    help="noise of the extra scored facade runs (fractions of the longest side); '' for none")
    ap.add_argument("--noise-points", type=int, default=100000)
    args = ap.parse_args()

    bindir = os.path.join(args.build, "bin")
    synth = os.path.join(bindir, "pcl_subsym_synth")
    tools = [t for t in ("pcl_subsym_features", "pcl_subsym_detect") if os.path.exists(os.path.join(bindir, t))]
    detect = os.path.join(bindir, "pcl_subsym_detect")
    scorer = os.path.join(bindir, "pcl_subsym_bench_score")
    if not os.path.exists(scorer):
        scorer = None
    result = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "runs": [],
    }
    with tempfile.TemporaryDirectory(prefix="pcl_subsym_bench_") as tmp:
        for scene in args.scenes.split(","):
            for n in [int(s) for s in args.sizes.split(",")]:
                cloud = os.path.join(tmp, "%s_%d.pcd" % (scene, n))
                run([synth, "--scene", scene, "-o", cloud, "--truth", cloud[:-4] + "_truth",
                     "--points", str(n), "--seed", args.seed])
                for tool in tools:
                    outdir = os.path.join(tmp, "%s_%s_%d" % (tool, scene, n))
                    wall, rss, _ = run_measured([os.path.join(bindir, tool), cloud, "-o", outdir])
                    entry = {"tool": tool, "scene": scene, "points": n, "wall_s": round(wall, 4),
                             "peak_rss_mib": round(rss, 1)}
                    report = os.path.join(outdir, "report.json")
                    if os.path.exists(report):
                        with open(report) as f:
                            entry["timings_s"] = json.load(f).get("timings_s", {})
                    if tool == "pcl_subsym_detect":
                        entry["noise"] = 0.0
                        if scorer:
                            entry["score"] = score_run(scorer, outdir, cloud[:-4] + "_truth")
                    result["runs"].append(entry)
                    print("%-22s %-9s %7d pts  %7.2f s  %7.1f MiB  %s" % (
                        tool, scene, n, wall, rss, json.dumps(entry.get("timings_s", {}))), flush=True)
                    if "score" in entry:
                        print("%-22s %-9s %7d pts  %s" % ("  score", scene, n, score_line(entry["score"])),
                              flush=True)
                feat = os.path.join(bindir, "pcl_subsym_bench_features")
                if os.path.exists(feat):
                    wall, rss, out = run_measured([feat, cloud])
                    entry = {"tool": "pcl_subsym_bench_features", "scene": scene, "points": n,
                             "wall_s": round(wall, 4), "peak_rss_mib": round(rss, 1)}
                    entry.update(json.loads(out))
                    result["runs"].append(entry)
                    print("%-22s %-9s %7d pts  %s" % ("bench_features", scene, n, out.strip()), flush=True)
        # Noisy facades, detected and scored (the SPEC's F1 >= 0.9 at 0.2 % and 0.5 % noise).
        levels = [float(x) for x in args.noise_levels.split(",") if x.strip()]
        if os.path.exists(detect) and levels:
            n = args.noise_points
            for noise in levels:
                cloud = os.path.join(tmp, "facade_%d_noise%g.pcd" % (n, noise))
                run([synth, "--scene", "facade", "-o", cloud, "--truth", cloud[:-4] + "_truth",
                     "--points", str(n), "--seed", args.seed, "--noise", repr(noise)])
                outdir = cloud[:-4] + "_detect"
                wall, rss, _ = run_measured([detect, cloud, "-o", outdir])
                entry = {"tool": "pcl_subsym_detect", "scene": "facade", "points": n, "noise": noise,
                         "wall_s": round(wall, 4), "peak_rss_mib": round(rss, 1)}
                with open(os.path.join(outdir, "report.json")) as f:
                    entry["timings_s"] = json.load(f).get("timings_s", {})
                if scorer:
                    entry["score"] = score_run(scorer, outdir, cloud[:-4] + "_truth")
                result["runs"].append(entry)
                label = "facade~%g" % noise
                print("%-22s %-9s %7d pts  %7.2f s  %7.1f MiB" % ("pcl_subsym_detect", label, n, wall, rss),
                      flush=True)
                if "score" in entry:
                    print("%-22s %-9s %7d pts  %s" % ("  score", label, n, score_line(entry["score"])), flush=True)
        # The Poisson stage (detect's resampling of noisy input) against pcl::Poisson's own
        # work on the same cloud and depth (bench/bench_poisson.cpp).
        poisson = os.path.join(bindir, "pcl_subsym_bench_poisson")
        if os.path.exists(poisson):
            wall, rss, out = run_measured([poisson])
            entry = {"tool": "pcl_subsym_bench_poisson", "wall_s": round(wall, 4), "peak_rss_mib": round(rss, 1)}
            entry.update(json.loads(out))
            result["runs"].append(entry)
            print("%-22s %s" % ("bench_poisson", out.strip()), flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    print("wrote", args.out)


if __name__ == "__main__":
    sys.exit(main())
