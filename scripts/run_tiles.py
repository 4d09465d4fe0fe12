#!/usr/bin/python3
"""Run pcl_subsym_detect on every tile of a tiled scan through Dask distributed.

TILEDIR is the output of pcl_subsym_tile: TILEDIR/manifest.json lists the tiles, and the
result of tile <name> goes to TILEDIR/results/<name>/ (the OUTDIR of pcl_subsym_detect),
which pcl_subsym_merge reads afterwards.

A tile is DONE when TILEDIR/results/<name>/report.json (a finished detection) or
TILEDIR/results/<name>/skipped.json (detect rejected the tile with exit 2) exists and
parses as JSON. DONE tiles are never run again, so an interrupted run resumes where it
stopped; delete TILEDIR/results to compute everything again (e.g. with another --config).

One Dask task per tile that is not DONE runs
    pcl_subsym_detect TILEDIR/<file> -o TILEDIR/results/<name> [--config F]
Exit 0 is a finished tile; exit 2 (bad input: too few points, all points on a line, ...)
writes skipped.json = {"exit_code": 2, "error": "<detect's error: line>"} and is not
retried; exit 1, a signal or a lost worker is a failure that Dask retries.

Usable as a command (see --help) and as a module: run_tiles(tiledir, client=...) returns a
summary dict, and emit_slurm(tiledir, job_path) writes a Slurm array job instead.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shlex
import shutil
import signal
import subprocess
import sys
import time
import uuid

RESULTS_DIR = "results"
REPORT_NAME = "report.json"
SKIPPED_NAME = "skipped.json"
MANIFEST_NAME = "manifest.json"
TILE_LIST_NAME = "tiles.txt"
SLOT_RESOURCE = "tile_slot"
LOCK_MESSAGE = "another pcl_subsym run is writing here"
LOCK_WAIT_S = 300.0
DEFAULT_RETRIES = 3
DEFAULT_SLURM_CPUS = 2
DEFAULT_SLURM_JOB_NAME = "pcl_subsym_tiles"


class TileDirError(ValueError):
    """TILEDIR/manifest.json is missing or invalid; str() is the full one-line message."""


class UsageError(ValueError):
    """A bad option value (missing detect tool, unreadable config, ...)."""


# ---------------------------------------------------------------------- manifest and state


def manifest_path(tiledir: str) -> str:
    """Path of TILEDIR/manifest.json, spelt the way the user gave TILEDIR."""
    return os.path.join(tiledir, MANIFEST_NAME)


def _valid_tile_name(name: object) -> bool:
    """A tile name is a single path component without whitespace (it names a directory)."""
    return (isinstance(name, str) and name not in ("", ".", "..") and "/" not in name
            and "\\" not in name and not any(c.isspace() for c in name) and "\0" not in name)


def load_manifest(tiledir: str) -> dict:
    """Read and check TILEDIR/manifest.json.

    Only what the runner relies on is checked: the format tag and version, and for every
    tile a unique name (a single path component) and a relative file path. Raises
    TileDirError with the message `TILEDIR/manifest.json: <problem>`.
    """
    path = manifest_path(tiledir)

    def fail(problem: str) -> TileDirError:
        return TileDirError(f"{path}: {problem}")

    if not os.path.isdir(tiledir):
        raise fail("no such directory" if not os.path.exists(tiledir) else
                   "TILEDIR is not a directory")
    if not os.path.exists(path):
        raise fail("no such file (tiling not finished, or not a pcl_subsym_tile output)")
    try:
        with open(path, "rb") as f:
            data = json.loads(f.read().decode("utf-8"))
    except OSError as e:
        raise fail(f"cannot read ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise fail("not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise fail(f"not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    if not isinstance(data, dict):
        raise fail("not a JSON object")
    if data.get("format") != "pcl_subsym_tiles":
        raise fail(f"\"format\" is {json.dumps(data.get('format'))}, expected \"pcl_subsym_tiles\"")
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise fail(f"\"version\" is {json.dumps(version)}, expected 1")
    if version > 1:
        raise fail(f"version {version} is newer than this runner understands (1)")
    tiles = data.get("tiles")
    if not isinstance(tiles, list):
        raise fail("\"tiles\" is missing or not a list")
    seen = set()
    for k, tile in enumerate(tiles):
        if not isinstance(tile, dict):
            raise fail(f"tiles[{k}] is not an object")
        name = tile.get("name")
        if not _valid_tile_name(name):
            raise fail(f"tiles[{k}]: \"name\" {json.dumps(name)} is not a valid directory name")
        if name in seen:
            raise fail(f"tiles[{k}]: duplicate tile name \"{name}\"")
        seen.add(name)
        file = tile.get("file")
        if not isinstance(file, str) or not file or os.path.isabs(file) or "\n" in file:
            raise fail(f"tile {name}: \"file\" {json.dumps(file)} is not a path relative to TILEDIR")
        points = tile.get("num_points")
        if points is not None and (not isinstance(points, int) or isinstance(points, bool) or points < 0):
            raise fail(f"tile {name}: \"num_points\" {json.dumps(points)} is not a count")
    return data


def _json_file_ok(path: str) -> bool:
    """True when PATH exists and parses as JSON."""
    try:
        with open(path, "rb") as f:
            json.loads(f.read().decode("utf-8"))
        return True
    except (OSError, ValueError):
        return False


def tile_done(tiledir: str, name: str) -> bool:
    """True when tile NAME is DONE: results/<name>/report.json or skipped.json parses as JSON."""
    out = os.path.join(tiledir, RESULTS_DIR, name)
    return (_json_file_ok(os.path.join(out, REPORT_NAME))
            or _json_file_ok(os.path.join(out, SKIPPED_NAME)))


def check_tile_files(tiledir: str, manifest: dict, tiles: list[dict]) -> None:
    """Raise TileDirError when a tile file listed in the manifest is missing."""
    for tile in tiles:
        if not os.path.isfile(os.path.join(tiledir, tile["file"])):
            raise TileDirError(f"{manifest_path(tiledir)}: tile {tile['name']}: "
                               f"file {tile['file']} does not exist in TILEDIR")


# ---------------------------------------------------------------------- tools and options


def find_detect(detect: str | None = None) -> str:
    """Absolute path of pcl_subsym_detect: DETECT if given, else the repository's build, else PATH."""
    if detect:
        path = detect if os.sep in detect else (shutil.which(detect) or detect)
        if not os.path.isfile(path) or not os.access(path, os.X_OK):
            raise UsageError(f"--detect {detect}: not an executable file")
        return os.path.abspath(path)
    here = os.path.dirname(os.path.abspath(__file__))
    local = os.path.normpath(os.path.join(here, "..", "build", "bin", "pcl_subsym_detect"))
    if os.path.isfile(local) and os.access(local, os.X_OK):
        return local
    found = shutil.which("pcl_subsym_detect")
    if found:
        return os.path.abspath(found)
    raise UsageError(f"pcl_subsym_detect not found: not at {local} and not on PATH; "
                     "build the project or pass --detect PATH")


def check_config(config: str | None, detect: str) -> str | None:
    """Absolute path of the --config file after pcl_subsym_detect accepted it, or None.

    A config the tool rejects would make every tile exit 2 (and be skipped), so it is
    checked once here with `pcl_subsym_detect --config F --print-config`.
    """
    if config is None:
        return None
    if not os.path.isfile(config):
        raise UsageError(f"--config {config}: no such file")
    config = os.path.abspath(config)
    try:
        proc = subprocess.run([detect, "--config", config, "--print-config"], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise UsageError(f"cannot run {detect} to check --config: {e}") from None
    if proc.returncode != 0:
        line = _error_line(proc.stderr.decode("utf-8", "replace")) or f"exit {proc.returncode}"
        raise UsageError(f"--config {config} rejected by pcl_subsym_detect: {line}")
    return config


def _error_line(stderr_text: str) -> str:
    """The tool's last `error:` line, else its last non-empty stderr line, else ''."""
    lines = [ln.strip() for ln in stderr_text.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    return errors[-1] if errors else (lines[-1] if lines else "")


def _tail(stderr_text: str, n: int = 3) -> str:
    """The last N non-empty lines of a tool's stderr joined by ' | '."""
    lines = [ln.strip() for ln in stderr_text.splitlines() if ln.strip()]
    return " | ".join(lines[-n:])


def available_cores() -> int:
    """Cores this process may run on (the affinity mask, so cgroup/Slurm limits count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


# ---------------------------------------------------------------------- the task


def _die_with_parent_fn():
    """A preexec_fn that makes the child get SIGKILL when the thread that started it dies.

    A Dask worker killed while detect runs would otherwise leave detect running, holding
    the lock on the tile's OUTDIR while the task runs again elsewhere. Linux only; None
    where prctl is not available.
    """
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def preexec():
        prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:
            os._exit(137)

    return preexec


def _write_skipped(outdir: str, error: str) -> None:
    """Write OUTDIR/skipped.json atomically (temporary file, then rename)."""
    os.makedirs(outdir, exist_ok=True)
    tmp = os.path.join(outdir, f".{SKIPPED_NAME}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump({"exit_code": 2, "error": error}, f, ensure_ascii=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, os.path.join(outdir, SKIPPED_NAME))
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def run_tile_task(tiledir: str, name: str, file: str, detect: str, config: str | None,
                  topic: str | None, use_slot: bool, num_points: int | None) -> dict:
    """Dask task: run pcl_subsym_detect on one tile (idempotent; safe to run again).

    Returns {"name", "status": "done" | "skipped" | "already_done", "seconds", "points",
    "error", "worker", "omp_threads"}. Raises RuntimeError on exit 1, a signal, a missing
    report.json after exit 0, or a tile file this worker cannot see, so that Dask retries.
    OMP_NUM_THREADS is the worker's thread count when tasks hold a whole worker
    (USE_SLOT, the local cluster), else 1 (each worker thread runs its own tile).
    """
    worker = None
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):
        pass
    address = getattr(worker, "address", "local")
    state = getattr(worker, "state", None)
    nthreads = getattr(state, "nthreads", None) if state is not None else getattr(worker, "nthreads", None)
    omp = max(1, int(nthreads or 1)) if use_slot else 1

    def event(kind: str, **fields) -> None:
        if worker is not None and topic:
            try:
                worker.log_event(topic, {"kind": kind, "tile": name, "worker": address,
                                         "pid": os.getpid(), **fields})
            except Exception:
                pass

    outdir = os.path.join(tiledir, RESULTS_DIR, name)
    result = {"name": name, "status": "done", "seconds": 0.0, "points": num_points,
              "error": None, "worker": address, "omp_threads": omp}
    if tile_done(tiledir, name):
        result["status"] = "already_done"
        return result
    event("start")
    try:
        src = os.path.join(tiledir, file)
        if not os.path.isfile(src):
            raise RuntimeError(f"{src}: not visible on worker {address} (TILEDIR must be on a "
                               "file system shared by the client and all workers)")
        cmd = [detect, src, "-o", outdir] + (["--config", config] if config else [])
        env = dict(os.environ, OMP_NUM_THREADS=str(omp))
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            start = time.monotonic()
            try:
                proc = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE, env=env,
                                      preexec_fn=_die_with_parent_fn())
            except OSError as e:
                raise RuntimeError(f"cannot run {detect} on worker {address}: {e}") from None
            result["seconds"] = time.monotonic() - start
            stderr = proc.stderr.decode("utf-8", "replace")
            if proc.returncode == 2 and LOCK_MESSAGE in stderr:
                # A previous attempt's detect (e.g. of a worker that died) still holds
                # the OUTDIR: wait for it, then use its result if it finished.
                if tile_done(tiledir, name):
                    result["status"] = "already_done"
                    event("finish", status="already_done")
                    return result
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{outdir}: still locked by another run after "
                                       f"{LOCK_WAIT_S:.0f} s: {_error_line(stderr)}")
                time.sleep(2.0)
                continue
            break
        if proc.returncode == 0:
            try:
                with open(os.path.join(outdir, REPORT_NAME), "rb") as f:
                    report = json.loads(f.read().decode("utf-8"))
            except (OSError, ValueError) as e:
                raise RuntimeError(f"exit 0 but {outdir}/{REPORT_NAME} is missing or invalid ({e})") from None
            if result["points"] is None and isinstance(report, dict):
                result["points"] = report.get("num_points")
        elif proc.returncode == 2:
            error = _error_line(stderr) or "exit 2 without a message"
            _write_skipped(outdir, error)
            result["status"] = "skipped"
            result["error"] = error
        elif proc.returncode < 0:
            try:
                signame = signal.Signals(-proc.returncode).name
            except ValueError:
                signame = str(-proc.returncode)
            raise RuntimeError(f"pcl_subsym_detect killed by {signame} on worker {address}"
                               + (f": {_tail(stderr)}" if stderr.strip() else ""))
        else:
            raise RuntimeError(f"pcl_subsym_detect exit {proc.returncode} on worker {address}: "
                               f"{_tail(stderr) or 'no message'}")
    except BaseException as e:
        event("fail", error=str(e) if isinstance(e, Exception) else type(e).__name__)
        raise
    event("finish", status=result["status"])
    return result


# ---------------------------------------------------------------------- progress


class Progress:
    """Progress on stderr: a redrawn bar on a TTY, one line per finished tile otherwise."""

    def __init__(self, total: int, enabled: bool, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total = total
        self.finished = 0
        self.running = 0
        self.retried = 0
        self.skipped = 0
        self.failed = 0
        self._drawn = ""

    def _bar(self) -> str:
        width = 20
        filled = width if self.total == 0 else (width * self.finished) // self.total
        extra = f", {self.failed} failed" if self.failed else ""
        return (f"tiles [{'#' * filled}{'.' * (width - filled)}] {self.finished}/{self.total}"
                f"  ({self.running} running, {self.retried} retried, {self.skipped} skipped{extra})")

    def draw(self) -> None:
        """Redraw the bar (TTY only) when its text changed."""
        if not self.tty:
            return
        text = self._bar()
        if text != self._drawn:
            self.stream.write("\r" + text + "\033[K")
            self.stream.flush()
            self._drawn = text

    def message(self, line: str) -> None:
        """Print a line (above the bar on a TTY)."""
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\033[K" + line + "\n")
            self._drawn = ""
            self.draw()
        else:
            self.stream.write(line + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = ""


# ---------------------------------------------------------------------- the run


def _format_points(points) -> str:
    return f" ({points} points)" if isinstance(points, int) else ""


def _failure_text(future) -> str:
    """One line describing why a future ended in error."""
    try:
        exc = future.exception()
    except Exception as e:  # the scheduler may have forgotten it
        return f"{type(e).__name__}: {e}"
    if type(exc).__name__ == "KilledWorker":
        return "the worker running it died too many times (KilledWorker)"
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0] if "\n" in text else text


def _local_cluster(workers: int, threads_per_worker: int):
    """A LocalCluster of WORKERS processes with THREADS_PER_WORKER threads and one tile slot each.

    Its log messages below ERROR are silenced: the runner reports failed attempts and
    tiles lost with a worker itself.
    """
    import logging

    from distributed import LocalCluster
    return LocalCluster(n_workers=workers, threads_per_worker=threads_per_worker, processes=True,
                        resources={SLOT_RESOURCE: 1}, dashboard_address=None,
                        silence_logs=logging.ERROR)


def _workers_have_slots(client) -> bool:
    """True when every connected worker declares the tile_slot resource."""
    try:
        infos = client.scheduler_info().get("workers", {})
    except Exception:
        return False
    return bool(infos) and all(w.get("resources", {}).get(SLOT_RESOURCE, 0) >= 1 for w in infos.values())


def run_tiles(tiledir: str, client=None, workers: int | None = None, threads_per_worker: int = 1,
              detect: str | None = None, config: str | None = None, retries: int = DEFAULT_RETRIES,
              progress: bool = True, on_finished=None) -> dict:
    """Run pcl_subsym_detect on every tile of TILEDIR that is not DONE and return a summary.

    client: a distributed.Client to use (its workers must see TILEDIR and the detect tool
    at the same paths); None starts a LocalCluster of WORKERS processes (default: cores /
    THREADS_PER_WORKER) that is closed at the end. On the local cluster each worker runs
    one tile at a time with OMP_NUM_THREADS = THREADS_PER_WORKER; on another client each
    worker thread runs its own tile with OMP_NUM_THREADS=1, unless every worker declares
    the resource tile_slot=1 (then one tile per worker with its thread count).
    retries: Dask retries of a failed tile (exit 1 or a signal). progress: print progress
    on stderr. on_finished(result, summary): called in this thread after each finished
    tile (result = the task's dict, or {"name", "status": "failed", "error"}).

    Summary keys: tiles, already_done, run, skipped, failed (list of names), failures
    ({name: message}), retried (extra attempts), points (in the tiles run or skipped),
    wall_s, workers, results ({name: result}), all_done.
    Raises TileDirError (bad manifest) and UsageError (bad option).
    """
    t0 = time.monotonic()
    tiledir = os.path.abspath(tiledir)
    manifest = load_manifest(tiledir)
    tiles = manifest["tiles"]
    todo = [t for t in tiles if not tile_done(tiledir, t["name"])]
    already = len(tiles) - len(todo)
    check_tile_files(tiledir, manifest, todo)
    if retries < 0:
        raise UsageError("--retries must be >= 0")
    if threads_per_worker < 1:
        raise UsageError("--threads-per-worker must be >= 1")
    if workers is not None and workers < 1:
        raise UsageError("--workers must be >= 1")
    summary = {"tiles": len(tiles), "already_done": already, "run": 0, "skipped": 0, "failed": [],
               "failures": {}, "retried": 0, "points": 0, "wall_s": 0.0, "workers": 0,
               "results": {}, "all_done": False}
    if todo:
        detect = find_detect(detect)
        config = check_config(config, detect)
    show = Progress(len(tiles), progress)
    show.finished = already
    if already:
        show.message(f"resumed: {already} of {len(tiles)} tiles already done")
    if not todo:
        summary["all_done"] = True
        summary["wall_s"] = time.monotonic() - t0
        return summary

    import distributed
    try:
        import cloudpickle
        if __name__ != "__main__":
            cloudpickle.register_pickle_by_value(sys.modules[__name__])
    except (ImportError, AttributeError, ValueError):
        pass

    cluster = None
    own_client = client is None
    if own_client:
        if workers is None:
            workers = max(1, available_cores() // threads_per_worker)
        workers = min(workers, len(todo))
        cluster = _local_cluster(workers, threads_per_worker)
        client = distributed.Client(cluster)
        use_slot = threads_per_worker > 1
    else:
        use_slot = _workers_have_slots(client)

    topic = f"pcl_subsym_run_tiles-{uuid.uuid4().hex}"
    events: queue.Queue = queue.Queue()
    subscribed = False
    try:
        client.subscribe_topic(topic, lambda ev: events.put(ev[1]))
        subscribed = True
    except Exception:
        pass

    by_future = {}
    attempts: dict[str, int] = {}
    running: dict[str, str] = {}
    try:
        summary["workers"] = len(client.scheduler_info().get("workers", {}))
        extra = {"resources": {SLOT_RESOURCE: 1}} if use_slot else {}
        for tile in todo:
            fut = client.submit(run_tile_task, tiledir, tile["name"], tile["file"], detect, config,
                                topic if subscribed else None, use_slot, tile.get("num_points"),
                                pure=False, retries=retries, **extra)
            by_future[fut] = tile
        ac = distributed.as_completed(list(by_future))
        pending = {t["name"] for t in todo}

        def drain_events() -> None:
            while True:
                try:
                    msg = events.get_nowait()
                except queue.Empty:
                    return
                if not isinstance(msg, dict) or msg.get("tile") not in pending:
                    continue
                name = msg["tile"]
                if msg.get("kind") == "start":
                    attempts[name] = attempts.get(name, 0) + 1
                    if attempts[name] > 1:
                        summary["retried"] += 1
                        show.retried = summary["retried"]
                    if name in running:
                        show.message(f"tile {name} attempt {attempts[name] - 1} lost with worker "
                                     f"{running[name]}; running it again on {msg.get('worker', '?')}")
                    running[name] = msg.get("worker", "?")
                elif msg.get("kind") == "fail":
                    running.pop(name, None)
                    show.message(f"tile {name} attempt {attempts.get(name, 1)} failed: "
                                 f"{msg.get('error', '?')}")
                elif msg.get("kind") == "finish":
                    running.pop(name, None)
                show.running = len(running)

        show.draw()
        while not ac.is_empty():
            if not ac.has_ready():
                drain_events()
                show.draw()
                time.sleep(0.1)
                continue
            fut = next(ac)
            drain_events()
            tile = by_future[fut]
            name = tile["name"]
            pending.discard(name)
            running.pop(name, None)
            show.running = len(running)
            if fut.status == "finished":
                res = fut.result()
                summary["results"][name] = res
                if isinstance(res.get("points"), int):
                    summary["points"] += res["points"]
                if res["status"] == "skipped":
                    summary["skipped"] += 1
                    show.skipped += 1
                    show.finished += 1
                    show.message(f"tile {name} skipped (exit 2) after {res['seconds']:.1f} s: {res['error']}")
                else:
                    summary["run"] += 1
                    show.finished += 1
                    how = "done" if res["status"] == "done" else "done (by an earlier attempt)"
                    show.message(f"tile {name} {how} in {res['seconds']:.1f} s{_format_points(res.get('points'))}")
            else:
                text = _failure_text(fut)
                res = {"name": name, "status": "failed", "error": text}
                summary["results"][name] = res
                summary["failed"].append(name)
                summary["failures"][name] = text
                show.failed += 1
                show.message(f"tile {name} FAILED after {attempts.get(name, retries + 1)} attempts: {text}")
            show.draw()
            if on_finished is not None:
                on_finished(res, summary)
    except BaseException:
        for fut in by_future:
            fut.cancel()
        raise
    finally:
        show.close()
        if subscribed:
            try:
                client.unsubscribe_topic(topic)
            except Exception:
                pass
        if own_client:
            client.close()
            cluster.close()

    for tile in todo:
        name = tile["name"]
        if name not in summary["failed"] and not tile_done(tiledir, name):
            text = (f"the worker finished it but {RESULTS_DIR}/{name} is not DONE here "
                    "(is TILEDIR on a shared file system?)")
            summary["failed"].append(name)
            summary["failures"][name] = text
            summary["results"][name] = {"name": name, "status": "failed", "error": text}
    summary["all_done"] = not summary["failed"]
    summary["wall_s"] = time.monotonic() - t0
    return summary


def summary_line(summary: dict) -> str:
    """The one-line summary printed at the end of a run."""
    return (f"summary: {summary['tiles']} tiles: {summary['run']} run, {summary['skipped']} skipped (exit 2), "
            f"{summary['already_done']} already done, {len(summary['failed'])} failed after retries; "
            f"{summary['retried']} retried; wall time {summary['wall_s']:.1f} s")


# ---------------------------------------------------------------------- Slurm


_SLURM_BODY = r'''
TILES="$TILEDIR/tiles.txt"
i="${SLURM_ARRAY_TASK_ID:?SLURM_ARRAY_TASK_ID is not set (submit with sbatch)}"
line="$(sed -n "$((i + 1))p" "$TILES")"
if [ -z "$line" ]; then
  echo "error: $TILES: no line for array task $i" >&2
  exit 2
fi
name="${line%% *}"
file="${line#* }"
out="$TILEDIR/results/$name"
if [ -s "$out/report.json" ] || [ -s "$out/skipped.json" ]; then
  echo "tile $name: already done"
  exit 0
fi
if [ ! -f "$TILEDIR/$file" ]; then
  echo "error: $TILEDIR/$file: no such tile file" >&2
  exit 1
fi
err="$(mktemp "${TMPDIR:-/tmp}/pcl_subsym_tile.XXXXXX")"
trap 'rm -f "$err"' EXIT
start=$(date +%s)
set +e
if [ -n "$CONFIG" ]; then
  OMP_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}" "$DETECT" "$TILEDIR/$file" -o "$out" --config "$CONFIG" 2>"$err"
else
  OMP_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}" "$DETECT" "$TILEDIR/$file" -o "$out" 2>"$err"
fi
rc=$?
set -e
cat "$err" >&2
if [ "$rc" -eq 0 ]; then
  echo "tile $name: done in $(( $(date +%s) - start )) s"
  exit 0
fi
if [ "$rc" -eq 2 ] && ! grep -q "another pcl_subsym run is writing here" "$err"; then
  msg="$(grep '^error:' "$err" | tail -n 1 || true)"
  [ -n "$msg" ] || msg="$(grep -v '^[[:space:]]*$' "$err" | tail -n 1 || true)"
  [ -n "$msg" ] || msg="exit 2 without a message"
  msg="$(printf '%s' "$msg" | tr '\000-\037' ' ')"
  msg="${msg//\\/\\\\}"
  msg="${msg//\"/\\\"}"
  mkdir -p "$out"
  printf '{"exit_code": 2, "error": "%s"}\n' "$msg" > "$out/.skipped.json.$$"
  mv -f "$out/.skipped.json.$$" "$out/skipped.json"
  echo "tile $name: skipped (exit 2): $msg"
  exit 0
fi
echo "tile $name: FAILED (exit $rc); submit the job again to retry (done tiles are skipped)" >&2
exit 1
'''


def _sbatch_quote(value: str) -> str:
    """VALUE for an #SBATCH line: double-quoted when it holds whitespace."""
    if any(c.isspace() for c in value) or '"' in value:
        if '"' in value or "\n" in value:
            raise UsageError(f"{value}: a path with double quotes or newlines cannot go into an #SBATCH line")
        return f'"{value}"'
    return value


def emit_slurm(tiledir: str, job_path: str, detect: str | None = None, config: str | None = None,
               cpus: int = DEFAULT_SLURM_CPUS, job_name: str = DEFAULT_SLURM_JOB_NAME) -> dict:
    """Write a Slurm array job over all tiles of TILEDIR and TILEDIR/tiles.txt; run nothing.

    Array task k runs the tile on line k+1 of tiles.txt ("name file"), skips it when DONE
    (report.json or skipped.json present and non-empty), runs detect with
    OMP_NUM_THREADS=$SLURM_CPUS_PER_TASK and writes skipped.json on exit 2. Returns
    {"job": path, "tile_list": path, "tiles": T, "done": D}.
    """
    tiledir = os.path.abspath(tiledir)
    manifest = load_manifest(tiledir)
    tiles = manifest["tiles"]
    if not tiles:
        raise TileDirError(f"{manifest_path(tiledir)}: the manifest lists no tiles")
    todo = [t for t in tiles if not tile_done(tiledir, t["name"])]
    check_tile_files(tiledir, manifest, todo)
    if cpus < 1:
        raise UsageError("--slurm-cpus must be >= 1")
    if not job_name or any(c.isspace() for c in job_name):
        raise UsageError("--slurm-job-name must be a non-empty word")
    detect = find_detect(detect)
    config = check_config(config, detect)
    tile_list = os.path.join(tiledir, TILE_LIST_NAME)
    with open(tile_list + ".tmp", "w", encoding="utf-8") as f:
        for t in tiles:
            f.write(f"{t['name']} {t['file']}\n")
    os.replace(tile_list + ".tmp", tile_list)
    head = "\n".join([
        "#!/bin/bash",
        f"#SBATCH --job-name={job_name}",
        f"#SBATCH --array=0-{len(tiles) - 1}",
        f"#SBATCH --cpus-per-task={cpus}",
        f"#SBATCH --output={_sbatch_quote(os.path.join(tiledir, 'slurm-%A_%a.log'))}",
        "# pcl_subsym_detect on one tile of a pcl_subsym_tile directory per array task;",
        "# written by scripts/run_tiles.py --emit-slurm. Submit it again to retry failed",
        "# tiles (done ones are skipped), then run pcl_subsym_merge on TILEDIR.",
        "set -euo pipefail",
        f"TILEDIR={shlex.quote(tiledir)}",
        f"DETECT={shlex.quote(detect)}",
        f"CONFIG={shlex.quote(config) if config else chr(39) * 2}",
    ])
    job_path = os.path.abspath(job_path)
    with open(job_path, "w", encoding="utf-8") as f:
        f.write(head + "\n" + _SLURM_BODY.lstrip("\n"))
    os.chmod(job_path, os.stat(job_path).st_mode | 0o111)
    return {"job": job_path, "tile_list": tile_list, "tiles": len(tiles), "done": len(tiles) - len(todo)}


# ---------------------------------------------------------------------- command line


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run_tiles.py",
        description="Run pcl_subsym_detect on every tile of a pcl_subsym_tile directory through Dask "
                    "distributed (one task per tile), resuming where an earlier run stopped.",
        epilog="Without --scheduler a LocalCluster of worker processes on this machine runs the tiles, "
               "each worker one tile at a time with OMP_NUM_THREADS = its thread count. With --scheduler "
               "the tasks go to your cluster: TILEDIR, the detect tool and --config must then be on a "
               "file system shared by this machine and every worker, at the same paths; each worker thread "
               "runs one tile with OMP_NUM_THREADS=1 unless all workers were started with "
               "'--resources tile_slot=1' (then one tile per worker with its --nthreads). "
               "Exit status: 0 every tile DONE, 1 some tile failed after its retries, 2 bad usage or TILEDIR. "
               "Afterwards: pcl_subsym_merge TILEDIR -o OUTDIR.")
    p.add_argument("tiledir", metavar="TILEDIR", help="output directory of pcl_subsym_tile (holds manifest.json)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (e.g. tcp://head:8786); TILEDIR must be shared")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: cores / threads per worker, at most the tiles to run)")
    p.add_argument("--threads-per-worker", type=int, default=1, metavar="T",
                   help="threads of each local worker = OMP_NUM_THREADS of its detect run (default: 1)")
    p.add_argument("--detect", metavar="PATH",
                   help="pcl_subsym_detect to run (default: the repository's build/bin, else PATH)")
    p.add_argument("--config", metavar="F", help="parameter overrides passed to every detect run (JSON)")
    p.add_argument("--retries", type=int, default=DEFAULT_RETRIES, metavar="R",
                   help=f"retries of a tile that fails with exit 1 or a signal (default: {DEFAULT_RETRIES})")
    p.add_argument("--emit-slurm", metavar="JOB.sh",
                   help="run nothing: write a Slurm array job over the tiles (and TILEDIR/tiles.txt)")
    p.add_argument("--slurm-cpus", type=int, default=DEFAULT_SLURM_CPUS, metavar="C",
                   help=f"--cpus-per-task of the Slurm job (default: {DEFAULT_SLURM_CPUS})")
    p.add_argument("--slurm-job-name", default=DEFAULT_SLURM_JOB_NAME, metavar="NAME",
                   help=f"job name of the Slurm job (default: {DEFAULT_SLURM_JOB_NAME})")
    p.add_argument("--quiet", action="store_true", help="no progress output (the summary is still printed)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.emit_slurm:
            info = emit_slurm(args.tiledir, args.emit_slurm, detect=args.detect, config=args.config,
                              cpus=args.slurm_cpus, job_name=args.slurm_job_name)
            tiledir = os.path.abspath(args.tiledir)
            print(f"wrote {info['job']} (array of {info['tiles']} tiles, {info['done']} already done) "
                  f"and {info['tile_list']}")
            if info["tiles"] > 1000:
                print(f"note: {info['tiles']} array tasks: Slurm's default MaxArraySize is 1001; "
                      "ask your admins or split tiles.txt", file=sys.stderr)
            print(f"submit:  sbatch {shlex.quote(info['job'])}")
            print(f"merge:   pcl_subsym_merge {shlex.quote(tiledir)} -o OUTDIR   (after the job finished)")
            return 0
        if args.scheduler and (args.workers is not None or args.threads_per_worker != 1):
            raise UsageError("--workers and --threads-per-worker set up the local cluster; "
                             "they cannot be used with --scheduler")
        client = None
        if args.scheduler:
            try:
                import distributed
            except ImportError:
                raise UsageError("python3-distributed is not installed") from None
            try:
                client = distributed.Client(args.scheduler, timeout=30)
            except (OSError, TimeoutError, ValueError) as e:
                raise UsageError(f"cannot connect to the scheduler at {args.scheduler}: {e}") from None
        try:
            summary = run_tiles(args.tiledir, client=client, workers=args.workers,
                                threads_per_worker=args.threads_per_worker, detect=args.detect,
                                config=args.config, retries=args.retries, progress=not args.quiet)
        finally:
            if client is not None:
                client.close()
    except (TileDirError, UsageError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"error: {e} (install python3-distributed)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: finished tiles are kept; run again to resume", file=sys.stderr)
        return 130
    print(summary_line(summary))
    if summary["failed"]:
        print(f"failed tiles ({len(summary['failed'])}):", file=sys.stderr)
        for name in summary["failed"]:
            print(f"  {name}: {summary['failures'][name]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
