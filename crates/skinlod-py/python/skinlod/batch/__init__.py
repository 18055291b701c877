"""A whole folder of models through one set of settings, on this machine or on a Ray cluster:
`skinlod.batch(src, out, ...)` and `python -m skinlod.batch SRC -o OUT ...` (this package's
__main__.py; a package rather than a module so that `-m` runs it without importing it twice).

It writes what `skinlod batch` writes for the same folder and options, through the same
library (skinlod-gltf's `batch` module, reached through the private functions of the
extension): every .glb/.gltf under SRC simplified into OUT at its relative path
(`<stem>_lod<i>.glb` per level of `ratios`, or `<stem>.glb` with one `ratio`), the same
bytes; `OUT/manifest.jsonl` with the same lines (only `seconds` and `timings` differ), which
a re-run reads to skip every file whose input, options and outputs are unchanged; and
`report.md` / `report.svg`.

One driver serves both modes. It plans the batch, reads each file to run (with the external
buffers and images of a .gltf) and hands the bytes to a worker, which simplifies it in a
private temporary folder and hands the outputs back as bytes; the driver writes them (all
or nothing) and appends the file's manifest line at once, so that a killed batch resumes
where it stopped. Workers therefore need no shared disk.

Each file runs in a fresh Python process of its own (a child interpreter started with
`subprocess`, fed its request on stdin), so a crash, a time limit (`timeout`: the child is
killed) or a memory limit (`max_memory`: the extension's counting allocator ends the child
with exit code 86) fails that file alone, with the CLI's wording. Locally at most `jobs`
children run at once, each with `RAYON_NUM_THREADS = max(1, cores // jobs)`. On Ray
(`ray="127.0.0.1:6379"`, any address `ray.init` takes) each file is a task
(`num_cpus=1`, one task per Ray worker process, no retries) that starts the same child on
its node, so limits and crashes read the same there; the driver keeps as many tasks in
flight as `jobs` (default: the cluster's CPUs) and, past `timeout` plus a grace for a node
that stopped answering, cancels a task (`ray.cancel(force=True)`). Every node needs this
package installed, nothing else.
"""

import argparse
import json
import math
import os
import pickle
import select
import shutil
import subprocess
import sys
import tempfile
import time

from .. import _skinlod

__all__ = ["batch", "main"]

# Seconds a child may take to start (import the module, read its request) before its
# `timeout` starts counting; past it the file fails as timed out.
_STARTUP_SECONDS = 60.0
# Extra seconds the Ray driver waits past `timeout` for a task's own answer before it
# cancels the task (the task's child is killed at `timeout` on its node already; this is
# for a node that stopped answering).
_RAY_GRACE_SECONDS = 120.0
# What a child runs: `_child_main` below, imported from where this process imported it
# (that folder is put first on the child's path only when the child would not look there
# anyway, e.g. when this process found the package through a sys.path it changed itself).
_HERE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_CHILD = (
    "import sys; here = {here!r}; here in sys.path or sys.path.insert(0, here); "
    "from skinlod.batch import _child_main; _child_main()"
)


def _cores():
    """Cores this process may run on (its affinity, like Rust's available_parallelism)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _parse_bytes(text):
    """`4G`, `512M`, `100k` or plain bytes, in decimal units (1G = 10^9 bytes), as the CLI's
    `--max-memory` reads them; an int is taken as bytes. ValueError for anything else."""
    if isinstance(text, bool):
        raise ValueError(f"'{text}': expected a size like 4G, 512M or 100k")
    if isinstance(text, (int, float)):
        n, scale, shown = float(text), 1.0, text
    else:
        shown = text
        t = str(text).strip()
        scale = 1.0
        if t and t[-1].isascii() and t[-1].isalpha():
            scales = {"k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}
            if t[-1].lower() not in scales:
                raise ValueError(f"'{text}': expected a size like 4G, 512M or 100k")
            scale, t = scales[t[-1].lower()], t[:-1]
        try:
            n = float(t)
        except ValueError:
            raise ValueError(f"'{text}': expected a size like 4G, 512M or 100k") from None
    if not (n > 0 and math.isfinite(n)):
        raise ValueError(f"memory limit {shown} must be positive")
    return int(n * scale)


def _check_timeout(timeout):
    if timeout is None:
        return None
    t = float(timeout)
    if not (t > 0 and math.isfinite(t)):
        raise ValueError(f"timeout {timeout} must be a positive number of seconds")
    return t


# ----------------------------------------------------------------------------------------
# The worker: one file in a child process.


def _child_main():
    """The child process of one file: reads its request (pickled) on stdin, sets the heap
    limit, writes `S` (started) and then its pickled answer on stdout: `("ok", line_json,
    outputs)` or `("error", message)`. Anything else the process prints goes to stderr."""
    answer = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    files, input_json, options_json, src_display, max_memory = pickle.load(sys.stdin.buffer)
    if max_memory is not None:
        _skinlod._set_heap_limit(max_memory)
    answer.write(b"S")
    answer.flush()
    try:
        line, outputs = _skinlod._run_detached(files, input_json, options_json, src_display)
        result = ("ok", line, outputs)
    except Exception as e:  # the temporary folder failed: the file fails, with why
        result = ("error", str(e))
    pickle.dump(result, answer, protocol=pickle.HIGHEST_PROTOCOL)
    answer.flush()


def _supervise(files, input_json, options_json, src_display, max_memory, threads, timeout):
    """Runs one file in a child process and says what became of it: `("ok", line_json,
    outputs)`, `("error", message)` (the worker raised), `("timeout",)` (killed after
    `timeout` seconds from its start), `("memory",)` (exit code 86: over `max_memory`) or
    `("died", how)` (a signal or an exit code, and the last line of its stderr, as the CLI
    words it). Used by the local driver and, on its node, by a Ray task."""
    # A temporary folder of its own (run_detached works under TMPDIR), removed whatever
    # becomes of the child: a child killed at its time limit or ended at its memory limit
    # cannot clean up after itself.
    scratch = tempfile.mkdtemp(prefix="skinlod-worker-")
    try:
        return _supervise_in(scratch, files, input_json, options_json, src_display, max_memory, threads, timeout)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _supervise_in(scratch, files, input_json, options_json, src_display, max_memory, threads, timeout):
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads), TMPDIR=scratch)
    request = pickle.dumps((files, input_json, options_json, src_display, max_memory), protocol=pickle.HIGHEST_PROTOCOL)
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD.format(here=_HERE)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        try:
            proc.stdin.write(request)
            proc.stdin.close()
        except BrokenPipeError:
            pass  # it died before reading: its exit status says why
        out, err = bytearray(), bytearray()
        bufs = {proc.stdout.fileno(): out, proc.stderr.fileno(): err}
        spawned, started = time.monotonic(), None
        while bufs:
            wait = None
            if timeout is not None:
                deadline = started + timeout if started is not None else spawned + _STARTUP_SECONDS + timeout
                wait = deadline - time.monotonic()
                if wait <= 0:
                    proc.kill()
                    proc.wait()
                    return ("timeout",)
            ready, _, _ = select.select(list(bufs), [], [], wait)
            for fd in ready:
                chunk = os.read(fd, 1 << 20)
                if not chunk:
                    del bufs[fd]
                    continue
                bufs[fd].extend(chunk)
                if started is None and out[:1] == b"S":
                    started = time.monotonic()
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    if proc.returncode == _skinlod._OVER_MEMORY_EXIT:
        return ("memory",)
    if out[:1] == b"S" and len(out) > 1:
        try:
            return pickle.loads(bytes(out[1:]))
        except Exception:
            pass  # cut short: a crash after it started writing
    rc = proc.returncode
    how = f"signal {-rc}" if rc < 0 else f"exit code {rc}"
    lines = err.decode("utf-8", "replace").splitlines()
    last = lines[-1].strip() if lines else ""
    return ("died", f"{how}: {last}" if last else how)


def _ray_task(files, input_json, options_json, src_display, max_memory, timeout):
    """A Ray task: `_supervise` on the node it was scheduled on, one core, and that node's
    id (the driver counts the files each node ran)."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    return _supervise(files, input_json, options_json, src_display, max_memory, 1, timeout), node


# ----------------------------------------------------------------------------------------
# The driver.


class _Batch:
    """A planned batch: its settings and, per input in path order, its manifest line (Skip
    and Clash lines from the plan, the others as they finish)."""

    def __init__(self, src, out, options_json, jobs, timeout, max_memory, ray, progress):
        self.src, self.out = str(src), str(out)
        self.options_json = options_json
        self.jobs, self.timeout, self.max_memory = jobs, timeout, max_memory
        self.ray, self.progress = ray, progress
        self.start = time.monotonic()
        self.threads_per_job = 1
        planned = _skinlod._plan(self.src, self.out, options_json)
        self.lines = [None] * len(planned)
        self.queue = []
        for i, (kind, text) in enumerate(planned):
            if kind == "run":
                self.queue.append((i, text))
            else:
                self.lines[i] = text
        # Largest first, as the CLI does, so that a big file does not start last and run alone.
        self.queue.sort(key=lambda q: (-json.loads(q[1])["bytes"], q[0]))
        self.done = len(planned) - len(self.queue)
        self.nodes = {}

    def say(self, text):
        if self.progress:
            print(f"batch: {text}", file=sys.stderr, flush=True)

    def finished(self, i, input_json, result, seconds):
        """Records one file's result (`_supervise`'s, or `("read", message)` when the
        driver could not read it): its outputs written (all or nothing), its line appended
        to the manifest, a progress line."""
        kind = result[0]
        src, inp = self.src, input_json
        if kind == "ok":
            line, outputs = result[1], result[2]
            try:
                _skinlod._write_outputs(self.out, outputs)
            except (OSError, ValueError) as e:
                line = _skinlod._failed_line(inp, self.options_json, str(e), seconds)
        else:
            if kind == "read":  # the driver could not read the file: its own message
                message = result[1]
            elif kind == "timeout":
                message = _skinlod._timeout_message(src, inp, self.timeout)
            elif kind == "memory":
                message = _skinlod._memory_message(src, inp, self.max_memory or 0)
            else:  # "died" with how, or "error" with the worker's exception
                message = _skinlod._crash_message(src, inp, result[1])
            line = _skinlod._failed_line(inp, self.options_json, message, seconds)
        _skinlod._append_line(self.out, line)
        self.lines[i] = line
        self.done += 1
        record = json.loads(line)
        if record["status"] == "ok":
            what = f"ok, {record['seconds']:.1f} s"
        else:
            what = f"failed: {record.get('error', '')}"
        self.say(f"[{self.done}/{len(self.lines)}] {record['input']}: {what}")

    def run_local(self):
        from concurrent.futures import ThreadPoolExecutor, as_completed

        threads = max(1, _cores() // self.jobs)
        self.threads_per_job = threads

        def one(input_json):
            start = time.monotonic()
            try:
                files = _skinlod._files_of(self.src, input_json)
            except OSError as e:
                return ("read", str(e)), time.monotonic() - start
            result = _supervise(
                files, input_json, self.options_json, self.src, self.max_memory, threads, self.timeout
            )
            return result, time.monotonic() - start

        with ThreadPoolExecutor(max_workers=self.jobs) as pool:
            futures = {pool.submit(one, inp): (i, inp) for i, inp in self.queue}
            for f in as_completed(futures):
                i, inp = futures[f]
                result, seconds = f.result()
                self.finished(i, inp, result, seconds)

    def run_ray(self):
        ray = _import_ray()
        started_here = not ray.is_initialized()
        if started_here:
            address = None if self.ray is True else self.ray
            ray.init(address=address, log_to_driver=False, logging_level="WARNING", configure_logging=True)
        try:
            if self.jobs is None:
                self.jobs = max(1, int(ray.cluster_resources().get("CPU", 1)))
            self.threads_per_job = 1
            task = ray.remote(max_calls=1, num_cpus=1, max_retries=0)(_ray_task)
            queue = list(self.queue)
            running = {}  # ref -> (index, input_json, submitted)
            while queue or running:
                while queue and len(running) < self.jobs:
                    i, inp = queue.pop(0)
                    try:
                        files = _skinlod._files_of(self.src, inp)
                    except OSError as e:
                        self.finished(i, inp, ("read", str(e)), 0.0)
                        continue
                    ref = task.remote(files, inp, self.options_json, self.src, self.max_memory, self.timeout)
                    running[ref] = (i, inp, time.monotonic())
                if not running:
                    continue
                ready, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
                for ref in ready:
                    i, inp, submitted = running.pop(ref)
                    try:
                        result, node = ray.get(ref)
                        self.nodes[node] = self.nodes.get(node, 0) + 1
                    except Exception as e:  # the task's worker died, or the node
                        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
                        result = ("died", f"{type(e).__name__}: {first}")
                    self.finished(i, inp, result, time.monotonic() - submitted)
                if self.timeout is not None:
                    now = time.monotonic()
                    for ref, (i, inp, submitted) in list(running.items()):
                        if now - submitted > self.timeout + _STARTUP_SECONDS + _RAY_GRACE_SECONDS:
                            ray.cancel(ref, force=True)
                            del running[ref]
                            self.finished(i, inp, ("timeout",), now - submitted)
        finally:
            if started_here:
                ray.shutdown()


def _import_ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError(
            f"skinlod.batch(ray=...) needs Ray on this machine and every node: pip install ray ({e})"
        ) from None
    return ray


def _options_json(ratio, ratios, options):
    if ratio is not None and ratios is not None:
        raise ValueError("give ratio or ratios, not both")
    opts = dict(options)
    if ratio is not None:
        opts["ratio"] = float(ratio)
    if ratios is not None:
        opts["ratios"] = [float(r) for r in (ratios.split(",") if isinstance(ratios, str) else ratios)]
    if isinstance(opts.get("clips"), str):
        opts["clips"] = opts["clips"].split(",")
    return _skinlod._batch_options(json.dumps(opts))


def _prepare(src, out, *, ratios=None, ratio=None, jobs=None, timeout=None, max_memory=None, ray=None, progress=True, **options):
    """Checks the settings and plans the batch (creating `out`): ValueError for bad options,
    OSError for a source that is no folder or an output folder that cannot be made,
    ImportError for `ray` without Ray. Nothing is simplified yet."""
    options_json = _options_json(ratio, ratios, options)
    timeout = _check_timeout(timeout)
    if max_memory is not None:
        max_memory = _parse_bytes(max_memory)
    if jobs is not None:
        jobs = int(jobs)
        if jobs < 1:
            raise ValueError(f"jobs {jobs} must be at least 1")
    if ray:
        _import_ray()
    elif jobs is None:
        jobs = _cores()
    return _Batch(src, out, options_json, jobs, timeout, max_memory, ray, progress)


def _execute(b):
    planned = [json.loads(line)["status"] for line in b.lines if line is not None]
    if planned:
        skipped, refused = planned.count("skipped"), planned.count("failed")
        b.say(f"{skipped} skipped (unchanged since a finished run), {refused} refused (outputs clash), of {len(b.lines)}")
    if b.ray:
        b.run_ray()
    else:
        b.run_local()
    _skinlod._finish(b.out, b.lines)
    statuses = [json.loads(line)["status"] for line in b.lines]
    summary = {
        "files": len(b.lines),
        "ok": statuses.count("ok"),
        "skipped": statuses.count("skipped"),
        "failed": statuses.count("failed"),
        "manifest": os.path.join(b.out, "manifest.jsonl"),
        "report": os.path.join(b.out, "report.md"),
        "jobs": b.jobs,
        "threads_per_job": b.threads_per_job,
        "seconds": time.monotonic() - b.start,
    }
    if b.ray:
        summary["ray_nodes"] = dict(b.nodes)
    return summary


def batch(src, out, *, ratios=None, ratio=None, jobs=None, timeout=None, max_memory=None, ray=None, progress=True, **options):
    """Simplifies every .glb and .gltf under `src` into `out`, as `skinlod batch` does, and
    returns the summary `skinlod batch --json` prints: `files`, `ok`, `skipped`, `failed`,
    `manifest` and `report` (paths), `jobs`, `threads_per_job`, `seconds` (wall clock of
    the run), and on Ray `ray_nodes` (files run per node id).

    `ratio` makes one LOD per file (`<stem>.glb`); else `ratios` (default 0.5, 0.25, 0.1; a
    list or "0.5,0.25") makes a chain (`<stem>_lod<i>.glb`). `options` are the CLI's other
    settings by their flag names: `method`, `max_influences`, `max_error`, `normals`,
    `crease_angle`, `allow_outside_paths`, `frames`, `fit_poses`, `clips`, `all_frames`,
    `separate_meshes`, `samples`, `seams`, `refit` (a bool).

    `jobs`: files at once (default: this machine's cores, or the Ray cluster's CPUs).
    `timeout` (seconds, counted from when the file's worker process is up: Python's own
    start-up is not charged to the file) and `max_memory` (bytes or "2G", decimal units;
    the Rust heap of the file's worker, counted by skinlod's allocator as in the CLI) fail
    a file that goes over them; the rest go on. `ray`: a cluster address for
    `ray.init` (True: `ray.init()`'s default); every node needs skinlod installed, no shared
    disk. `progress`: a line per finished file on stderr.

    A file that fails does not raise: its manifest line says why, with the message
    `skinlod simplify` prints for it. Bad settings raise ValueError before any work; a
    source that is not a folder, OSError."""
    return _execute(
        _prepare(src, out, ratios=ratios, ratio=ratio, jobs=jobs, timeout=timeout, max_memory=max_memory, ray=ray, progress=progress, **options)
    )


# ----------------------------------------------------------------------------------------
# python -m skinlod.batch


def _ratio(text):
    try:
        r = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (0 < r <= 1):
        raise argparse.ArgumentTypeError(f"ratio {text} is not in (0, 1]")
    return r


def _ratios(text):
    return [_ratio(t) for t in text.split(",")]


def _arg(convert):
    def parse(text):
        try:
            return convert(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


def _parser():
    p = argparse.ArgumentParser(
        prog="python -m skinlod.batch",
        description="Simplify every .glb/.gltf under SRC into OUT, as `skinlod batch` does (same files, same "
        "manifest.jsonl), on this machine or on a Ray cluster (--ray).",
    )
    p.add_argument("src", metavar="SRC", help="folder of models (recursively; hidden files and OUT left out)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder (LODs, manifest.jsonl, report.md)")
    levels = p.add_mutually_exclusive_group()
    levels.add_argument("--ratio", type=_ratio, help="one LOD per file keeping this fraction (<stem>.glb)")
    levels.add_argument("--ratios", type=_ratios, help="a LOD chain per file (default 0.5,0.25,0.1)")
    p.add_argument("-j", "--jobs", type=int, help="files at once (default: the cores, or the Ray cluster's CPUs)")
    p.add_argument("--timeout", type=_arg(_check_timeout), metavar="SECONDS", help="fail a file that takes longer")
    p.add_argument("--max-memory", type=_arg(_parse_bytes), metavar="BYTES", help="fail a file whose heap grows past this (4G, 512M)")
    p.add_argument("--ray", metavar="ADDRESS", help="run on the Ray cluster at ADDRESS (ray.init(address=...), e.g. 127.0.0.1:6379 or auto)")
    p.add_argument("--max-influences", type=int, help="most influences per vertex (0 = as many as glTF allows, 8)")
    p.add_argument("--method", help="static, mohr, decoro or articulated")
    p.add_argument("--max-error", type=float, help="error bound, a fraction of the bounding-box diagonal")
    p.add_argument("--normals", choices=["auto", "keep", "rebuild"])
    p.add_argument("--crease-angle", type=float, metavar="DEG")
    p.add_argument("--allow-outside-paths", action="store_true", default=None)
    p.add_argument("--frames", type=int, help="frames sampled per clip")
    p.add_argument("--fit-poses", type=int, help="fit poses, the bind pose included")
    p.add_argument("--clips", help="clips to sample, by name or index, comma-separated")
    p.add_argument("--all-frames", action="store_true", default=None)
    p.add_argument("--separate-meshes", action="store_true", default=None)
    p.add_argument("--samples", type=int, help="samples per pose for the error report")
    p.add_argument("--seams", choices=["keep", "price"], help="price (default): seams may be crossed at the price of the texture that slides; keep: seams move only along themselves")
    p.add_argument("--refit", choices=["on", "off"], help="on (default): refit the articulated method's positions to the original surface in the fit poses; off: the collapses' own positions")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    return p


_OPTION_FLAGS = (
    "max_influences", "method", "max_error", "normals", "crease_angle", "allow_outside_paths",
    "frames", "fit_poses", "clips", "all_frames", "separate_meshes", "samples", "seams",
)


def main(argv=None):
    """`python -m skinlod.batch`: exit code 0, 1 when a file failed, 2 for bad arguments
    (argparse's, bad option values, a SRC that is not a folder, --ray without Ray)."""
    args = _parser().parse_args(argv)
    options = {k: getattr(args, k) for k in _OPTION_FLAGS if getattr(args, k) is not None}
    if args.refit is not None:
        options["refit"] = args.refit == "on"
    try:
        b = _prepare(
            args.src, args.output, ratio=args.ratio, ratios=args.ratios, jobs=args.jobs, timeout=args.timeout,
            max_memory=args.max_memory, ray=args.ray, progress=not args.quiet, **options,
        )
    except (ValueError, OSError, ImportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        summary = _execute(b)
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary, indent=2))
    text = (
        f"batch: {summary['files']} files: {summary['ok']} simplified, {summary['skipped']} skipped, "
        f"{summary['failed']} failed ({summary['manifest']})"
    )
    if summary["failed"]:
        print(f"error: {text}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"{text} in {summary['seconds']:.1f} s", file=sys.stderr)
    return 0
