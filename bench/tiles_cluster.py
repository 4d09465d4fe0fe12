#!/usr/bin/python3
"""Benchmark scripts/run_tiles.py on a tiled scan with Dask LocalClusters.

Given a TILEDIR (the output of pcl_subsym_tile, ideally many small tiles) it runs every
tile three times, clearing TILEDIR/results before each run:

1. a LocalCluster of 1 worker process (1 thread, OMP_NUM_THREADS=1),
2. a LocalCluster of 2 such workers: wall times and the speed-up 1 -> 2 workers,
3. 2 workers again, and after a few tiles finished one worker process that is running a
   tile gets SIGKILL (its pid from client.run(os.getpid)); its nanny restarts it and Dask
   runs the lost tile again. The run must still end with every tile DONE and, for every
   tile, the same report.json minus "timings_s" (or the same skipped.json) as run 2.

The wall times cover run_tiles only (the cluster is started before and closed after); the
1-minute load averages before and after are recorded because other work on the machine
skews the speed-up. Writes a JSON (default bench/tiles_cluster.json) and prints it. TILEDIR/results holds the
kill run's results afterwards.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "scripts"))

import run_tiles as rt  # noqa: E402


def machine_description() -> str:
    """CPU model, usable cores, OS and the Python/distributed versions."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import distributed
    return (f"{model}, {rt.available_cores()} usable cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, distributed {distributed.__version__}")


def clear_results(tiledir: str) -> None:
    """Delete TILEDIR/results."""
    shutil.rmtree(os.path.join(tiledir, rt.RESULTS_DIR), ignore_errors=True)


def collect_results(tiledir: str, tiles: list[dict]) -> dict:
    """{name: report.json minus "timings_s" | {"skipped": skipped.json} | None} for every tile."""
    out = {}
    for tile in tiles:
        base = os.path.join(tiledir, rt.RESULTS_DIR, tile["name"])
        try:
            with open(os.path.join(base, rt.REPORT_NAME), encoding="utf-8") as f:
                report = json.load(f)
            report.pop("timings_s", None)
            out[tile["name"]] = report
            continue
        except (OSError, ValueError):
            pass
        try:
            with open(os.path.join(base, rt.SKIPPED_NAME), encoding="utf-8") as f:
                out[tile["name"]] = {"skipped": json.load(f)}
        except (OSError, ValueError):
            out[tile["name"]] = None
    return out


def timed_run(tiledir: str, workers: int, detect: str, config: str | None, progress: bool,
              on_finished_factory=None) -> tuple[float, dict, dict]:
    """Run all tiles on a fresh LocalCluster of WORKERS 1-thread processes.

    on_finished_factory(client) -> callback passed to run_tiles. Returns (wall seconds of
    run_tiles, its summary, extra facts from the callback factory's .facts if any).
    """
    import logging

    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        client.wait_for_workers(workers, timeout=120)
        callback = on_finished_factory(client) if on_finished_factory else None
        t0 = time.monotonic()
        summary = rt.run_tiles(tiledir, client=client, detect=detect, config=config,
                               progress=progress, on_finished=callback)
        wall = time.monotonic() - t0
        facts = dict(getattr(callback, "facts", {}))
        if facts.get("killed_pid") is not None:
            after = client.run(os.getpid)
            facts["worker_pids_after"] = sorted(after.values())
            facts["restarted"] = facts["killed_pid"] not in after.values() and len(after) == workers
        return wall, summary, facts
    finally:
        client.close()
        cluster.close()


class KillAfter:
    """on_finished callback: SIGKILL a worker that is running a tile once N tiles finished."""

    def __init__(self, client, after: int):
        self.client = client
        self.after = after
        self.finished = 0
        self.facts = {"killed_pid": None}

    def __call__(self, result: dict, summary: dict) -> None:
        self.finished += 1
        if self.facts["killed_pid"] is not None or self.finished < self.after:
            return
        pids = self.client.run(os.getpid)
        processing = self.client.processing()
        busy = [addr for addr, keys in processing.items() if keys and addr in pids]
        if not busy:
            return  # nothing running right now: try again after the next tile
        addr = busy[0]
        pid = pids[addr]
        os.kill(pid, signal.SIGKILL)
        self.facts.update(killed_pid=pid, killed_worker=addr, killed_after_tiles=self.finished,
                          tasks_on_killed_worker=len(processing[addr]),
                          worker_pids_before=sorted(pids.values()))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("tiledir", metavar="TILEDIR", help="output directory of pcl_subsym_tile")
    p.add_argument("-o", "--output", default=os.path.join(HERE, "tiles_cluster.json"),
                   help="JSON to write (default: bench/tiles_cluster.json)")
    p.add_argument("--detect", metavar="PATH", help="pcl_subsym_detect (default: as run_tiles.py)")
    p.add_argument("--config", metavar="F", help="parameter overrides passed to every detect run")
    p.add_argument("--kill-after", type=int, default=2, metavar="K",
                   help="kill a worker once K tiles finished in the third run (default: 2)")
    p.add_argument("--progress", action="store_true", help="show run_tiles progress on stderr")
    args = p.parse_args(argv)
    try:
        import distributed  # noqa: F401
    except ImportError:
        print("error: python3-distributed is not installed", file=sys.stderr)
        return 2
    tiledir = os.path.abspath(args.tiledir)
    try:
        manifest = rt.load_manifest(tiledir)
        detect = rt.find_detect(args.detect)
        config = rt.check_config(args.config, detect)
    except (rt.TileDirError, rt.UsageError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    tiles = manifest["tiles"]
    if len(tiles) < args.kill_after + 2:
        print(f"error: {len(tiles)} tiles are too few to kill a worker after {args.kill_after}", file=sys.stderr)
        return 2
    points = sum(t.get("num_points") or 0 for t in tiles)

    load_before = os.getloadavg()
    runs = {}
    for workers in (1, 2):
        clear_results(tiledir)
        wall, summary, _ = timed_run(tiledir, workers, detect, config, args.progress)
        print(f"{workers} worker(s): {rt.summary_line(summary)}", file=sys.stderr)
        if not summary["all_done"]:
            print(f"error: the {workers}-worker run did not finish every tile: {summary['failures']}",
                  file=sys.stderr)
            return 1
        runs[workers] = (wall, collect_results(tiledir, tiles))

    clear_results(tiledir)
    wall, summary, facts = timed_run(tiledir, 2, detect, config, args.progress,
                                     on_finished_factory=lambda c: KillAfter(c, args.kill_after))
    print(f"kill run: {rt.summary_line(summary)}", file=sys.stderr)
    killed = collect_results(tiledir, tiles)
    reference = runs[2][1]
    differing = sorted(n for n in reference if killed.get(n) != reference[n])
    all_done = all(rt.tile_done(tiledir, t["name"]) for t in tiles) and summary["all_done"]

    result = {
        "tiles": len(tiles),
        "points": points,
        "one_worker_s": round(runs[1][0], 3),
        "two_workers_s": round(runs[2][0], 3),
        "speedup": round(runs[1][0] / runs[2][0], 3) if runs[2][0] > 0 else None,
        "one_and_two_workers_same_result": runs[1][1] == runs[2][1],
        "kill_test": {
            "killed_pid": facts.get("killed_pid"),
            "killed_after_tiles": facts.get("killed_after_tiles"),
            "worker_restarted": facts.get("restarted"),
            "retried": summary["retried"],
            "wall_s": round(wall, 3),
            "all_done": all_done,
            "same_result": not differing and facts.get("killed_pid") is not None,
            "differing_tiles": differing,
        },
        "machine": machine_description(),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    print(json.dumps(result, indent=2))
    ok = result["kill_test"]["all_done"] and result["kill_test"]["same_result"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
