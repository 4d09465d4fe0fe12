#!/usr/bin/python3
"""Tests of scripts/run_tiles.py on a small hand-made tile directory.

Usage: test_run_tiles.py [TOOL_DIR] [unittest arguments]: TOOL_DIR (else env
PCL_SUBSYM_TOOL_DIR) is the build's bin directory with pcl_subsym_synth and
pcl_subsym_detect. Exits 0 with "skipped: python3-distributed is not installed" when
`import distributed` fails.

The tile directory has two synthetic facade tiles of 5000 points and one tile of 5 points
(pcl_subsym_detect rejects it with exit 2); its rows files are empty, the runner does not
read them. Checked: a full run on a LocalCluster, a resumed run, bad manifests, retries with
a wrapper that fails once, a tile that fails after its retries, the module API with a
caller's client, and the --emit-slurm job script (bash -n, and array tasks run by hand).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
RUNNER = os.path.normpath(os.path.join(HERE, "..", "scripts", "run_tiles.py"))
TOOL_DIR = ""
TILE_NAMES = ["tile_0000_0000", "tile_0001_0000", "tile_0002_0000"]


def tool(name: str) -> str:
    """Path of a built tool."""
    return os.path.join(TOOL_DIR, name)


def write_wrapper(path: str, counter_dir: str, fail_times: int, real: str) -> None:
    """A fake detect: counts attempts per OUTDIR; the first FAIL_TIMES exit 1, then REAL runs."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"""#!/bin/bash
cnt="{counter_dir}/$(basename "$3")"
n=$(( $(cat "$cnt" 2>/dev/null || echo 0) + 1 ))
echo "$n" > "$cnt"
if [ "$n" -le {fail_times} ]; then echo "error: simulated failure $n" >&2; exit 1; fi
exec "{real}" "$@"
""")
    os.chmod(path, 0o755)


class RunTilesTest(unittest.TestCase):
    """run_tiles.py against a 3-tile directory."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="test_run_tiles_")
        cls.source = os.path.join(cls.tmp, "source")
        os.makedirs(cls.source)
        tiles = []
        for k, name in enumerate(TILE_NAMES):
            file = f"{name}.pcd" if k < 2 else f"{name}.xyz"
            if k < 2:
                subprocess.run([tool("pcl_subsym_synth"), "--scene", "facade", "--points", "5000",
                                "--seed", str(k + 1), "-o", os.path.join(cls.source, file),
                                "--truth", os.path.join(cls.tmp, f"truth_{k}")],
                               check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                points = 5000
            else:
                with open(os.path.join(cls.source, file), "w", encoding="utf-8") as f:
                    f.write("0 0 0\n1 0 0\n0 1 0\n1 1 0.5\n0.5 0.5 1\n")
                points = 5
            open(os.path.join(cls.source, f"{name}.rows"), "wb").close()
            tiles.append({"name": name, "cell": [k, 0], "file": file, "rows_file": f"{name}.rows",
                          "num_points": points, "num_core_points": points,
                          "core_min": [k, 0], "core_max": [k + 1, 1],
                          "bounds_min": [0, 0, 0], "bounds_max": [1, 1, 1]})
        manifest = {"format": "pcl_subsym_tiles", "version": 1, "input": "/nonexistent/input.pcd",
                    "input_format": "pcd", "num_points": 10005, "plane": "xy", "axes": [0, 1],
                    "tile_size": 1.0, "overlap": 0.1, "origin": [0, 0], "grid": [3, 1], "spacing": 0.01,
                    "bounds_min": [0, 0, 0], "bounds_max": [3, 1, 1], "tiles": tiles}
        with open(os.path.join(cls.source, "manifest.json"), "w", encoding="utf-8") as f:
            json.dump(manifest, f, indent=1)
        cls.count = 0

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def fresh_tiledir(self) -> str:
        """A copy of the source tile directory without results."""
        type(self).count += 1
        path = os.path.join(self.tmp, f"tiles_{self.count}")
        shutil.copytree(self.source, path)
        return path

    def flaky_detect(self, name: str, fail_times: int) -> tuple[str, str]:
        """A wrapper of pcl_subsym_detect whose first FAIL_TIMES attempts per tile fail; its
        counter directory (one file per tile holding the attempts) and its path."""
        counters = os.path.join(self.tmp, f"counters_{name}")
        os.makedirs(counters)
        wrapper = os.path.join(self.tmp, f"{name}.sh")
        write_wrapper(wrapper, counters, fail_times, tool("pcl_subsym_detect"))
        return counters, wrapper

    def run_cli(self, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
        """Run run_tiles.py with this interpreter; output captured as text."""
        return subprocess.run([sys.executable, RUNNER, *args], capture_output=True, text=True,
                              timeout=120, env=env)

    def detect_args(self) -> list[str]:
        return ["--detect", tool("pcl_subsym_detect")]

    def assert_results(self, tiledir: str) -> None:
        """Tiles 0 and 1 have a report.json, tile 2 a skipped.json with exit_code 2."""
        for name in TILE_NAMES[:2]:
            with open(os.path.join(tiledir, "results", name, "report.json"), encoding="utf-8") as f:
                self.assertIn("groups", json.load(f))
        with open(os.path.join(tiledir, "results", TILE_NAMES[2], "skipped.json"), encoding="utf-8") as f:
            skipped = json.load(f)
        self.assertEqual(skipped["exit_code"], 2)
        self.assertTrue(skipped["error"].startswith("error:"), skipped)
        self.assertIn("points", skipped["error"])

    def test_full_run_and_resume(self):
        tiledir = self.fresh_tiledir()
        proc = self.run_cli(tiledir, "--workers", "2", *self.detect_args())
        self.assertEqual(proc.returncode, 0, proc.stderr)
        self.assert_results(tiledir)
        self.assertIn("tile tile_0000_0000 done in", proc.stderr)
        self.assertIn("(5000 points)", proc.stderr)
        self.assertIn("tile tile_0002_0000 skipped (exit 2)", proc.stderr)
        self.assertRegex(proc.stdout, r"summary: 3 tiles: 2 run, 1 skipped \(exit 2\), 0 already done, "
                                      r"0 failed after retries")
        report = os.path.join(tiledir, "results", TILE_NAMES[0], "report.json")
        before = os.stat(report).st_mtime_ns

        again = self.run_cli(tiledir, *self.detect_args())
        self.assertEqual(again.returncode, 0, again.stderr)
        self.assertIn("resumed: 3 of 3 tiles already done", again.stderr)
        self.assertRegex(again.stdout, r"0 run, 0 skipped \(exit 2\), 3 already done")
        self.assertEqual(os.stat(report).st_mtime_ns, before)

        quiet = self.run_cli(tiledir, "--quiet", *self.detect_args())
        self.assertEqual(quiet.returncode, 0)
        self.assertEqual(quiet.stderr, "")

    def test_partial_resume(self):
        tiledir = self.fresh_tiledir()
        os.makedirs(os.path.join(tiledir, "results", TILE_NAMES[2]))
        with open(os.path.join(tiledir, "results", TILE_NAMES[2], "skipped.json"), "w") as f:
            f.write('{"exit_code": 2, "error": "error: earlier"}\n')
        os.makedirs(os.path.join(tiledir, "results", TILE_NAMES[1]))
        with open(os.path.join(tiledir, "results", TILE_NAMES[1], "report.json"), "w") as f:
            f.write('{"groups": [')  # an unfinished report: not DONE
        omp_log = os.path.join(self.tmp, "omp.log")
        wrapper = os.path.join(self.tmp, "omp.sh")
        with open(wrapper, "w", encoding="utf-8") as f:
            f.write(f'#!/bin/bash\necho "$OMP_NUM_THREADS" >> "{omp_log}"\nexec "{tool("pcl_subsym_detect")}" "$@"\n')
        os.chmod(wrapper, 0o755)
        proc = self.run_cli(tiledir, "--workers", "1", "--threads-per-worker", "2", "--detect", wrapper)
        self.assertEqual(proc.returncode, 0, proc.stderr)
        with open(omp_log) as f:
            self.assertEqual(f.read().split(), ["2", "2"])
        self.assertIn("resumed: 1 of 3 tiles already done", proc.stderr)
        self.assertRegex(proc.stdout, r"2 run, 0 skipped \(exit 2\), 1 already done")
        with open(os.path.join(tiledir, "results", TILE_NAMES[1], "report.json")) as f:
            self.assertIn("groups", json.load(f))

    def test_bad_tiledir(self):
        missing = os.path.join(self.tmp, "no_such_dir")
        empty = os.path.join(self.tmp, "empty_dir")
        os.makedirs(empty, exist_ok=True)
        cases = {missing: None, empty: None}
        for k, text in enumerate(['{"format": "pcl_subsym_tiles", "version": 1, "tiles": [',
                                  '{"format": "other", "version": 1, "tiles": []}',
                                  '{"format": "pcl_subsym_tiles", "version": 1, "tiles": [{"name": "../x", "file": "a"}]}',
                                  '{"format": "pcl_subsym_tiles", "version": 1, "tiles": [{"name": "a", "file": "a.pcd"}]}']):
            d = os.path.join(self.tmp, f"bad_{k}")
            os.makedirs(d, exist_ok=True)
            with open(os.path.join(d, "manifest.json"), "w") as f:
                f.write(text)
            cases[d] = text
        for d in cases:
            proc = self.run_cli(d, *self.detect_args())
            self.assertEqual(proc.returncode, 2, (d, proc.stderr))
            lines = proc.stderr.splitlines()
            self.assertEqual(len(lines), 1, proc.stderr)
            self.assertTrue(lines[0].startswith(f"error: {os.path.join(d, 'manifest.json')}: "), lines[0])

        tiledir = self.fresh_tiledir()
        proc = self.run_cli(tiledir, "--detect", os.path.join(self.tmp, "no_such_tool"))
        self.assertEqual(proc.returncode, 2)
        self.assertIn("error: --detect", proc.stderr)
        self.assertFalse(os.path.exists(os.path.join(tiledir, "results")))

    def test_retry_then_success(self):
        tiledir = self.fresh_tiledir()
        counters, wrapper = self.flaky_detect("retry", 1)
        proc = self.run_cli(tiledir, "--workers", "2", "--detect", wrapper)
        self.assertEqual(proc.returncode, 0, proc.stderr)
        self.assert_results(tiledir)
        for name in TILE_NAMES:
            with open(os.path.join(counters, name)) as f:
                self.assertEqual(f.read().strip(), "2", name)
        self.assertIn("attempt 1 failed", proc.stderr)
        self.assertIn("simulated failure 1", proc.stderr)
        self.assertIn("3 retried", proc.stdout)

    def test_failure_after_retries(self):
        tiledir = self.fresh_tiledir()
        counters, wrapper = self.flaky_detect("fail", 99)
        proc = self.run_cli(tiledir, "--workers", "1", "--retries", "1", "--detect", wrapper)
        self.assertEqual(proc.returncode, 1, proc.stderr)
        self.assertIn("3 failed after retries", proc.stdout)
        self.assertIn("failed tiles (3):", proc.stderr)
        for name in TILE_NAMES:
            self.assertIn(f"  {name}: pcl_subsym_detect exit 1", proc.stderr)
            with open(os.path.join(counters, name)) as f:
                self.assertEqual(f.read().strip(), "2", name)
            self.assertFalse(os.path.exists(os.path.join(tiledir, "results", name, "report.json")))
            self.assertFalse(os.path.exists(os.path.join(tiledir, "results", name, "skipped.json")))

    def test_module_with_own_client(self):
        import logging

        sys.path.insert(0, os.path.dirname(RUNNER))
        import run_tiles as rt
        from distributed import Client, LocalCluster
        tiledir = self.fresh_tiledir()
        seen = []
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="make_current is deprecated", category=DeprecationWarning)
            cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        with cluster, Client(cluster) as client:
            summary = rt.run_tiles(tiledir, client=client, detect=tool("pcl_subsym_detect"), progress=False,
                                   on_finished=lambda res, s: seen.append(res["name"]))
            self.assertEqual(client.status, "running")
        self.assertEqual(sorted(seen), TILE_NAMES)
        self.assertTrue(summary["all_done"])
        self.assertEqual((summary["tiles"], summary["run"], summary["skipped"], summary["already_done"]),
                         (3, 2, 1, 0))
        self.assertEqual(summary["failed"], [])
        self.assertEqual(summary["results"][TILE_NAMES[0]]["omp_threads"], 1)
        self.assert_results(tiledir)
        again = rt.run_tiles(tiledir, detect=tool("pcl_subsym_detect"), progress=False)
        self.assertEqual((again["already_done"], again["run"], again["workers"]), (3, 0, 0))
        with self.assertRaises(rt.TileDirError):
            rt.run_tiles(os.path.join(self.tmp, "no_such_dir"), progress=False)

    def test_emit_slurm(self):
        tiledir = self.fresh_tiledir()
        job = os.path.join(self.tmp, "job.sh")
        proc = self.run_cli(tiledir, "--emit-slurm", job, "--slurm-cpus", "3", *self.detect_args())
        self.assertEqual(proc.returncode, 0, proc.stderr)
        self.assertIn("sbatch", proc.stdout)
        self.assertIn("pcl_subsym_merge", proc.stdout)
        self.assertFalse(os.path.exists(os.path.join(tiledir, "results")))
        self.assertTrue(os.access(job, os.X_OK))
        with open(job) as f:
            text = f.read()
        self.assertIn("#SBATCH --array=0-2\n", text)
        self.assertIn("#SBATCH --cpus-per-task=3\n", text)
        self.assertIn(f"#SBATCH --output={tiledir}/slurm-%A_%a.log\n", text)
        self.assertIn("#SBATCH --job-name=", text)
        with open(os.path.join(tiledir, "tiles.txt")) as f:
            rows = f.read().splitlines()
        self.assertEqual(rows, [f"{n} {n}.pcd" for n in TILE_NAMES[:2]] + [f"{TILE_NAMES[2]} {TILE_NAMES[2]}.xyz"])
        syntax = subprocess.run(["bash", "-n", job], capture_output=True, text=True)
        self.assertEqual(syntax.returncode, 0, syntax.stderr)

        env = dict(os.environ, SLURM_CPUS_PER_TASK="1")
        for index in (0, 2, 0):
            task = subprocess.run(["bash", job], capture_output=True, text=True, timeout=60,
                                  env=dict(env, SLURM_ARRAY_TASK_ID=str(index)))
            self.assertEqual(task.returncode, 0, task.stderr)
        self.assertIn("already done", task.stdout)
        with open(os.path.join(tiledir, "results", TILE_NAMES[0], "report.json")) as f:
            self.assertIn("groups", json.load(f))
        with open(os.path.join(tiledir, "results", TILE_NAMES[2], "skipped.json")) as f:
            skipped = json.load(f)
        self.assertEqual(skipped["exit_code"], 2)
        self.assertTrue(skipped["error"].startswith("error:"), skipped)
        outside = subprocess.run(["bash", job], capture_output=True, text=True, env=env)
        self.assertNotEqual(outside.returncode, 0)


def main() -> int:
    global TOOL_DIR
    try:
        import distributed  # noqa: F401
    except ImportError:
        print("skipped: python3-distributed is not installed")
        return 0
    args = sys.argv[1:]
    TOOL_DIR = args.pop(0) if args and os.path.isdir(args[0]) else os.environ.get("PCL_SUBSYM_TOOL_DIR", "")
    if not TOOL_DIR or not os.access(os.path.join(TOOL_DIR, "pcl_subsym_detect"), os.X_OK):
        print("error: give the build's bin directory (with pcl_subsym_detect and pcl_subsym_synth) "
              "as the first argument or in PCL_SUBSYM_TOOL_DIR", file=sys.stderr)
        return 2
    TOOL_DIR = os.path.abspath(TOOL_DIR)
    result = unittest.main(argv=[sys.argv[0], *args], exit=False, verbosity=2).result
    return 0 if result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
