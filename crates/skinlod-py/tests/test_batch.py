"""`skinlod.batch` and `python -m skinlod.batch`, locally and on a real two-node Ray cluster:
the same manifest lines (but `seconds` and `timings`) and the same bytes as the CLI's
`skinlod batch`, per-file failures with the words `skinlod simplify` prints, re-runs that
skip and touch nothing, time and memory limits that fail one file and not the others.

Needs the release CLI (target/release/skinlod, which test.sh builds) and the shared models
(skipped without them, a failure under SKINLOD_REQUIRE_SHARED=1); the Ray test needs Ray
(skipped without it, a failure under SKINLOD_REQUIRE_RAY=1, which test.sh sets in CI)."""
import base64
import json
import os
import pathlib
import secrets
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time

import pytest

import skinlod
from shared_paths import CLI, SHARED, required

MODELS = pathlib.Path(os.environ.get("SKINLOD_MODELS", SHARED))
BROKEN = {"trunc.glb", "magic.glb", "nan/nan.gltf"}


def tiny_skinned_gltf(nan=False):
    """A one-triangle skinned .gltf with its buffer in a data: URI; `nan` puts a NaN in
    POSITION (what the loader refuses, naming the vertex)."""
    pos = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
    if nan:
        pos[1] = (float("nan"), 0.0, 0.0)
    data = b"".join(struct.pack("<3f", *p) for p in pos)
    data += bytes([0, 0, 0, 0] * 3)  # JOINTS_0: joint 0
    data += b"".join(struct.pack("<4f", 1, 0, 0, 0) for _ in pos)  # WEIGHTS_0
    data += struct.pack("<3H", 0, 1, 2) + b"\0\0"
    views = [(0, 36), (36, 12), (48, 48), (96, 6)]
    uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    return {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(data), "uri": uri}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5121, "count": 3, "type": "VEC4"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}, "indices": 3}]}],
        "nodes": [{"mesh": 0, "skin": 0}, {"name": "root"}],
        "skins": [{"joints": [1]}],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0,
    }


def link(src, rel, model):
    """`src/rel` as a symbolic link to the shared `model` (files only: the batch does not
    follow links to folders)."""
    path = src / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.symlink_to(required(MODELS / model, "shared model"))


def make_library(src):
    """A source folder of small shared characters (a .gltf, two .glb, a .gltf with its .bin
    and .png) and three broken files (a cut .glb, a file that is no glTF, a NaN position)."""
    link(src, "SimpleSkin/SimpleSkin.gltf", "SimpleSkin/SimpleSkin.gltf")
    link(src, "RiggedFigure.glb", "RiggedFigure.glb")
    link(src, "chars/CesiumMan.glb", "CesiumMan.glb")
    # Copied, not linked: a link to a .bin resolves outside the model's folder, which the
    # loader refuses (the CLI says so; a batch worker, which gets only the files inside the
    # source folder, then reports the .bin missing).
    kay = required(MODELS / "KayKitMannequin", "shared model")
    shutil.copytree(kay, src / "KayKitMannequin")
    (src / "trunc.glb").write_bytes(required(MODELS / "CesiumMan.glb", "shared model").read_bytes()[:1000])
    (src / "magic.glb").write_bytes(b"this is not a glTF file")
    (src / "nan").mkdir()
    (src / "nan" / "nan.gltf").write_text(json.dumps(tiny_skinned_gltf(nan=True)))


def manifest(out):
    """`out`'s manifest lines by input, without what differs between runs."""
    lines = {}
    for text in (pathlib.Path(out) / "manifest.jsonl").read_text().splitlines():
        line = json.loads(text)
        line.pop("seconds")
        line.pop("timings", None)
        lines[line["input"]] = line
    return lines


def outputs(out):
    """Every .glb under `out`, relative path -> bytes."""
    out = pathlib.Path(out)
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*.glb"))}


def run_cli(*args, check=True):
    exe = required(CLI, "skinlod binary")
    return subprocess.run([str(exe), *map(str, args)], check=check, capture_output=True, text=True)


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    src = tmp_path_factory.mktemp("library") / "src"
    src.mkdir()
    make_library(src)
    return src


@pytest.fixture(scope="module")
def cli_batch(library, tmp_path_factory):
    """The CLI's `skinlod batch SRC -o OUT --ratio 0.25 -q` (exit 1: three files fail)."""
    out = tmp_path_factory.mktemp("cli") / "out"
    r = run_cli("batch", library, "-o", out, "--ratio", "0.25", "-q", check=False)
    assert r.returncode == 1, r.stderr
    assert "batch: 7 files: 4 simplified, 0 skipped, 3 failed" in r.stderr, r.stderr
    return out


@pytest.fixture(scope="module")
def py_batch(library, tmp_path_factory):
    out = tmp_path_factory.mktemp("py") / "out"
    summary = skinlod.batch(library, out, ratio=0.25, jobs=2, progress=False)
    return out, summary


def test_the_tiny_gltf_is_valid_but_for_its_nan(tmp_path):
    """The NaN file fails for its NaN alone: the same file without it loads."""
    good, bad = tmp_path / "good.gltf", tmp_path / "bad.gltf"
    good.write_text(json.dumps(tiny_skinned_gltf()))
    bad.write_text(json.dumps(tiny_skinned_gltf(nan=True)))
    assert skinlod.load(good).parts[0].mesh.triangle_count == 1
    with pytest.raises(ValueError, match="is not finite"):
        skinlod.load(bad)


def test_local_batch_fails_exactly_the_broken_files_with_the_cli_messages(py_batch, library, tmp_path):
    out, summary = py_batch
    assert {k: summary[k] for k in ("files", "ok", "skipped", "failed")} == {"files": 7, "ok": 4, "skipped": 0, "failed": 3}
    assert summary["manifest"] == os.path.join(str(out), "manifest.jsonl")
    assert (out / "report.md").is_file() and (out / "report.svg").is_file()
    lines = manifest(out)
    assert {k for k, l in lines.items() if l["status"] == "failed"} == BROKEN
    for rel in BROKEN:
        r = run_cli("simplify", f"{library}/{rel}", "-o", tmp_path / "x.glb", "--ratio", "0.25", "-q", check=False)
        assert r.returncode == 1
        assert r.stderr.startswith("error: "), r.stderr
        assert lines[rel]["error"] == r.stderr.strip()[len("error: "):], rel
        assert lines[rel]["outputs"] == []


def test_local_batch_writes_the_bytes_of_simplify(py_batch, library, tmp_path):
    out, _ = py_batch
    got = outputs(out)
    ok = [rel for rel, l in manifest(out).items() if l["status"] == "ok"]
    assert sorted(got) == sorted(str(pathlib.Path(rel).with_suffix(".glb")) for rel in ok)
    for rel in ok:
        want = tmp_path / "want.glb"
        run_cli("simplify", library / rel, "-o", want, "--ratio", "0.25", "-q")
        assert got[str(pathlib.Path(rel).with_suffix(".glb"))] == want.read_bytes(), rel


def test_local_batch_writes_what_the_cli_batch_writes(py_batch, cli_batch):
    out, _ = py_batch
    assert manifest(out) == manifest(cli_batch)
    assert list((out / "manifest.jsonl").read_text().splitlines()) != []
    order = lambda o: [json.loads(l)["input"] for l in (o / "manifest.jsonl").read_text().splitlines()]
    assert order(out) == order(cli_batch) == sorted(order(out))
    assert outputs(out) == outputs(cli_batch)


def test_a_rerun_skips_every_finished_file_and_rewrites_nothing(library, tmp_path, capsys):
    src = tmp_path / "src"
    link(src, "SimpleSkin/SimpleSkin.gltf", "SimpleSkin/SimpleSkin.gltf")
    link(src, "RiggedFigure.glb", "RiggedFigure.glb")
    out = tmp_path / "out"
    first = skinlod.batch(src, out, ratios=[0.5, 0.25], jobs=2)
    assert (first["ok"], first["failed"]) == (2, 0)
    progress = [l for l in capsys.readouterr().err.splitlines() if l.startswith("batch: [")]
    assert len(progress) == 2 and all(": ok, " in l for l in progress), progress
    before = manifest(out)
    stat = {p: (s.st_mtime_ns, s.st_ino) for p in out.rglob("*.glb") for s in [p.stat()]}
    assert len(stat) == 4, sorted(stat)  # two levels per file: <stem>_lod1.glb, _lod2.glb

    r = subprocess.run(
        [sys.executable, "-m", "skinlod.batch", str(src), "-o", str(out), "--ratios", "0.5,0.25", "-j", "2"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    summary_line = f"batch: 2 files: 0 simplified, 2 skipped, 0 failed ({out}/manifest.jsonl) in "
    assert summary_line in r.stderr, r.stderr
    after = manifest(out)
    assert {k: l["status"] for k, l in after.items()} == {k: "skipped" for k in before}
    assert {k: {**l, "status": "ok"} for k, l in after.items()} == before
    assert {p: (s.st_mtime_ns, s.st_ino) for p in out.rglob("*.glb") for s in [p.stat()]} == stat

    # Other options are another batch: every file is done again.
    again = skinlod.batch(src, out, ratios=[0.5, 0.25], frames=10, progress=False)
    assert (again["ok"], again["skipped"]) == (2, 0)


def test_a_time_limit_fails_the_slow_file_alone(tmp_path):
    """Michelle (28,106 triangles) takes over a second even on both cores (simplifying alone
    is about 0.6 s; CesiumMan, once the slow file here, now finishes in about 0.4 s), SimpleSkin
    and RiggedFigure a few hundredths to a tenth: at 0.5 s only Michelle is stopped."""
    src = tmp_path / "src"
    for rel in ("SimpleSkin.gltf", "RiggedFigure.glb", "Michelle.glb"):
        link(src, rel, "SimpleSkin/SimpleSkin.gltf" if rel == "SimpleSkin.gltf" else rel)
    out = tmp_path / "out"
    summary = skinlod.batch(src, out, ratio=0.25, jobs=2, timeout=0.5, progress=False)
    lines = manifest(out)
    assert {k: l["status"] for k, l in lines.items()} == {
        "Michelle.glb": "failed", "RiggedFigure.glb": "ok", "SimpleSkin.gltf": "ok"
    }
    assert lines["Michelle.glb"]["error"] == (
        f"{src}/Michelle.glb: stopped after 0.5 s, the batch's time limit (--timeout); nothing was written"
    )
    assert not (out / "Michelle.glb").exists()
    assert summary["failed"] == 1


def test_a_memory_limit_fails_the_big_file_alone(tmp_path):
    """Under a 10 MB heap (skinlod's counting allocator; measured: SimpleSkin and RiggedFigure
    pass at 4 MB, CesiumMan needs about 19 MB since the report holds one posed original per
    thread, over 40 MB before) only CesiumMan fails, as in the CLI."""
    src = tmp_path / "src"
    for rel in ("SimpleSkin.gltf", "RiggedFigure.glb", "CesiumMan.glb"):
        link(src, rel, "SimpleSkin/SimpleSkin.gltf" if rel == "SimpleSkin.gltf" else rel)
    out, cli = tmp_path / "out", tmp_path / "cli"
    skinlod.batch(src, out, ratio=0.25, jobs=2, max_memory="10M", progress=False)
    lines = manifest(out)
    assert {k: l["status"] for k, l in lines.items()} == {
        "CesiumMan.glb": "failed", "RiggedFigure.glb": "ok", "SimpleSkin.gltf": "ok"
    }
    assert lines["CesiumMan.glb"]["error"] == (
        f"{src}/CesiumMan.glb: needed more than 0.01 GB of memory, the batch's limit (--max-memory); nothing was written"
    )
    run_cli("batch", src, "-o", cli, "--ratio", "0.25", "--max-memory", "10M", "-q", check=False)
    assert manifest(cli) == lines
    assert outputs(cli) == outputs(out)


def test_bad_arguments_stop_before_any_work(library, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="decimate"):
        skinlod.batch(library, out, method="decimate")
    with pytest.raises(ValueError, match="unknown field `bogus`"):
        skinlod.batch(library, out, bogus=1)
    with pytest.raises(ValueError, match="not both"):
        skinlod.batch(library, out, ratio=0.5, ratios=[0.5])
    with pytest.raises(ValueError, match=r"ratio 1.5 is not in \(0, 1\]"):
        skinlod.batch(library, out, ratios=[0.5, 1.5])
    with pytest.raises(ValueError, match="positive number of seconds"):
        skinlod.batch(library, out, timeout=0)
    with pytest.raises(ValueError, match="expected a size like 4G"):
        skinlod.batch(library, out, max_memory="12X")
    with pytest.raises(OSError, match="not a folder"):
        skinlod.batch(tmp_path / "nothere", out)
    assert not out.exists()
    assert skinlod.batch.__module__ == "skinlod.batch"
    from skinlod.batch import main

    assert main([str(tmp_path / "nothere"), "-o", str(out), "-q"]) == 2
    assert main([str(library), "-o", str(out), "--method", "decimate", "-q"]) == 2
    for argv in (["--ratio", "2"], ["--max-memory", "12X"], ["--timeout", "-1"], ["--ratio", "0.5", "--ratios", "0.5"]):
        with pytest.raises(SystemExit) as e:
            main([str(library), "-o", str(out), *argv])
        assert e.value.code == 2, argv
    assert not out.exists()


# ----------------------------------------------------------------------------------------
# Ray


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def processes_mentioning(text):
    """Ids of the processes whose command line mentions `text` (this test's Ray folder)."""
    found = []
    for pid in os.listdir("/proc"):
        if pid.isdigit() and int(pid) != os.getpid():
            try:
                if text.encode() in pathlib.Path(f"/proc/{pid}/cmdline").read_bytes():
                    found.append(int(pid))
            except OSError:
                pass
    return found


@pytest.fixture
def ray_cluster():
    """A real local Ray cluster of two nodes (a head and a worker node, one CPU each), with
    token authentication (Ray 2.61 requires it): `(address, env)`, env with
    RAY_AUTH_TOKEN_PATH for the driver. Each node runs `ray start --block` as a child of
    this test and is stopped by its own process id (not `ray stop`, which would stop every
    Ray process on the machine); anything left that names this cluster's folder is killed
    by id after."""
    try:
        import ray  # noqa: F401
    except ImportError:
        if os.environ.get("SKINLOD_REQUIRE_RAY") == "1":
            pytest.fail("SKINLOD_REQUIRE_RAY=1 but ray is not importable (pip install -r requirements-dev.txt)")
        pytest.skip("ray is not installed (SKINLOD_REQUIRE_RAY=1 makes this a failure)")
    ray_exe = pathlib.Path(sys.executable).parent / "ray"
    # Short: Ray's unix sockets live under it (at most 107 bytes a path).
    folder = tempfile.mkdtemp(prefix="skinlod-ray-", dir="/tmp")
    token = pathlib.Path(folder) / "token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    env = dict(os.environ, RAY_AUTH_TOKEN_PATH=str(token))
    port = free_port()
    address = f"127.0.0.1:{port}"
    common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats", "--object-store-memory=200000000"]
    nodes = []

    def start(name, args):
        log = pathlib.Path(folder) / f"{name}.log"
        with open(log, "w") as f:
            p = subprocess.Popen([str(ray_exe), "start", "--block", *args, *common], env=env, stdout=f, stderr=subprocess.STDOUT)
        nodes.append(p)
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in log.read_text():
            if p.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"ray start ({name}) did not come up:\n{log.read_text()[-3000:]}")
            time.sleep(0.2)

    try:
        start("head", ["--head", f"--port={port}", "--include-dashboard=false", f"--temp-dir={folder}/ray"])
        start("worker", [f"--address={address}"])
        yield address, env
    finally:
        for p in reversed(nodes):
            p.send_signal(signal.SIGTERM)
        for p in reversed(nodes):
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
        for pid in processes_mentioning(folder):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        shutil.rmtree(folder, ignore_errors=True)


def test_ray_batch_on_two_nodes_writes_what_the_cli_batch_writes(ray_cluster, library, cli_batch, tmp_path):
    address, env = ray_cluster
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "skinlod.batch", str(library), "-o", str(out), "--ray", address, "--ratio", "0.25", "--json"],
        env=env, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 1, r.stderr  # the three broken files
    assert f"error: batch: 7 files: 4 simplified, 0 skipped, 3 failed ({out}/manifest.jsonl)" in r.stderr, r.stderr
    summary = json.loads(r.stdout)
    assert (summary["ok"], summary["failed"], summary["jobs"]) == (4, 3, 2)
    assert manifest(out) == manifest(cli_batch)
    assert outputs(out) == outputs(cli_batch)
    # Every file ran as a task, on both nodes (two in flight, one CPU each).
    assert sum(summary["ray_nodes"].values()) == 7
    assert len(summary["ray_nodes"]) == 2, summary["ray_nodes"]

    # A memory limit on a node fails that file alone, in the CLI's words (as locally: the
    # task runs the file in a child process whose exit code it reads).
    src = tmp_path / "src"
    for rel in ("SimpleSkin.gltf", "CesiumMan.glb"):
        link(src, rel, "SimpleSkin/SimpleSkin.gltf" if rel == "SimpleSkin.gltf" else rel)
    limited = tmp_path / "limited"
    r = subprocess.run(
        [sys.executable, "-m", "skinlod.batch", str(src), "-o", str(limited), "--ray", address, "--ratio", "0.25",
         "--max-memory", "10M", "-q"],
        env=env, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 1, r.stderr
    lines = manifest(limited)
    assert lines["SimpleSkin.gltf"]["status"] == "ok"
    assert lines["CesiumMan.glb"]["error"] == (
        f"{src}/CesiumMan.glb: needed more than 0.01 GB of memory, the batch's limit (--max-memory); nothing was written"
    )
