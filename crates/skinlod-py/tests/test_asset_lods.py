"""`Asset.simplify` and `Asset.lods` write byte for byte what the `skinlod` CLI writes with the
same options, and report what its `--json` reports (without `seconds` and the timings): both are the
library's one file-level path (skinlod-gltf's `AssetPlan`). Needs the release CLI
(target/release/skinlod, which test.sh builds) and the shared models."""
import json
import os
import pathlib
import subprocess

import pytest

import skinlod
from shared_paths import CLI, SHARED, required



def cli(*args):
    """Runs the CLI with `--json -q` and returns its report."""
    exe = required(CLI, "skinlod binary")
    out = subprocess.run([str(exe), *map(str, args), "--json", "-q"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def without(report, *keys):
    return {k: v for k, v in report.items() if k not in keys}


# RobotExpressive welds meshes that share a border and has rigid meshes; Fox is one skinned mesh.
@pytest.mark.parametrize(
    "model, args",
    [
        ("RobotExpressive.glb", {"ratio": 0.1}),
        ("Fox.glb", {"triangles": 300, "method": "static"}),
        ("Fox.glb", {"ratio": 0.25, "max_influences": 0, "frames": 12, "fit_poses": 5}),
    ],
)
def test_asset_simplify_writes_the_cli_bytes(tmp_path, model, args):
    src = required(SHARED / model, "shared model")
    flags = []
    for k, v in args.items():
        flags += [f"--{k.replace('_', '-')}", v]
    want = cli("simplify", src, "-o", tmp_path / "cli.glb", *flags)
    got = skinlod.load(src).simplify(tmp_path / "py.glb", **args)
    assert (tmp_path / "py.glb").read_bytes() == (tmp_path / "cli.glb").read_bytes()
    assert without(got, "output", "timings") == without(want, "output", "seconds", "timings")
    assert "seconds" not in got
    assert set(got["timings"]) == {"poses", "simplify", "report", "write"}


def test_asset_lods_writes_the_cli_bytes(tmp_path):
    src = required(SHARED / "Fox.glb", "shared model")
    want = cli("lods", src, "-o", tmp_path / "cli", "--ratios", "0.5,0.25,0.1")
    got = skinlod.load(src).lods(tmp_path / "py")
    for i in (1, 2, 3):
        name = f"Fox_lod{i}.glb"
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    strip = lambda r: {**without(r, "output_dir", "seconds", "timings"), "lods": [without(l, "output") for l in r["lods"]]}
    assert strip(got) == strip(want)


def test_more_influences_than_gltf_carries_are_refused_before_any_work(tmp_path):
    src = required(SHARED / "Fox.glb", "shared model")
    with pytest.raises(ValueError, match="at most 8 influences"):
        skinlod.load(src).simplify(tmp_path / "x.glb", ratio=0.5, max_influences=9)
    assert not (tmp_path / "x.glb").exists()


def test_asset_lods_writes_every_level_or_none(tmp_path):
    """A level that cannot be written (its name is taken by a folder) fails the chain before
    any work, and no level is left behind, as the CLI does it. (That a failure while the
    levels are put in place undoes the others is the CLI's robustness.rs, under a file size
    limit: the same library function.)"""
    src = required(SHARED / "Fox.glb", "shared model")
    out = tmp_path / "out"
    (out / "Fox_lod2.glb").mkdir(parents=True)
    with pytest.raises(ValueError, match="Fox_lod2.glb: cannot write output: the output is a folder"):
        skinlod.load(src).lods(out, [0.5, 0.25, 0.1], samples=500)
    assert sorted(p.name for p in out.iterdir()) == ["Fox_lod2.glb"]
    assert not any((out / "Fox_lod2.glb").iterdir())


def test_bad_chains_are_refused_before_any_work(tmp_path):
    asset = skinlod.load(required(SHARED / "Fox.glb", "shared model"))
    with pytest.raises(ValueError, match="at least one level"):
        asset.lods(tmp_path / "a", [])
    with pytest.raises(ValueError, match=r"ratio 1.5 is not in \(0, 1\]"):
        asset.lods(tmp_path / "b", [0.5, 1.5])
    with pytest.raises(ValueError, match="not both"):
        asset.simplify(tmp_path / "c.glb", ratio=0.5, triangles=100)
    assert not any(tmp_path.iterdir())


def test_files_outside_the_models_folder_are_read_only_when_allowed(tmp_path):
    """A .gltf whose buffer URI points out of its folder does not load (the mesh has no data)
    unless `allow_outside_paths=True`: a model must not make skinlod read other files."""
    src = required(SHARED / "KayKitMannequin" / "manny_med_mod.gltf", "shared model")
    doc = json.loads(src.read_text())
    for b in doc["buffers"]:
        b["uri"] = str(src.parent / b["uri"])  # absolute: outside tmp_path
    for i in doc.get("images", []):
        i["uri"] = "../" * 12 + str(src.parent / i["uri"]).lstrip("/")
    model = tmp_path / "model.gltf"
    model.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="outside the model's folder"):
        skinlod.load(model)
    asset = skinlod.load(model, allow_outside_paths=True)
    assert len(asset.parts) == len(skinlod.load(src).parts)
