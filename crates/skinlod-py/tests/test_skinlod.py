"""Tests of the Python module: the same engine as the Rust API, reached through numpy."""
import ast
import inspect
import os
import pathlib

import numpy as np
import pytest

import skinlod

SHARED = pathlib.Path(os.environ.get("SKINLOD_SHARED", pathlib.Path(__file__).resolve().parents[4] / "shared")) / "models"


@pytest.fixture
def shared():
    """The shared model folder. Without it the test skips (pytest counts and, with -rs as in
    test.sh, lists the skips), or fails under SKINLOD_REQUIRE_SHARED=1, which .ci/run sets:
    there a runner without the models must not go green by skipping."""
    if (SHARED / "MANIFEST.md").is_file():
        return SHARED
    why = f"no shared models at {SHARED} (set SKINLOD_SHARED to the folder that holds models/)"
    if os.environ.get("SKINLOD_REQUIRE_SHARED") == "1":
        pytest.fail(f"SKINLOD_REQUIRE_SHARED=1 but {why}")
    pytest.skip(why)


@pytest.fixture(scope="module")
def column():
    return skinlod.column(0.25, 3)


def test_articulated_beats_static_on_the_column(column):
    mesh, poses = column
    err = {}
    for method in ("static", "mohr", "articulated"):
        lod = skinlod.simplify(mesh, poses, triangles=1000, method=method)
        assert abs(lod.triangle_count - 1000) <= 2
        err[method] = skinlod.evaluate(mesh, lod, poses)["heldout"]["rms"]
    assert err["articulated"] < err["mohr"] < err["static"], err


def test_weights_are_on_the_simplex_under_the_limit(column):
    mesh, poses = column
    lod = skinlod.simplify(mesh, poses, ratio=0.1, max_influences=2)
    w, j = lod.weights, lod.joints
    assert w.shape == j.shape == (lod.vertex_count, lod.max_influences)
    assert lod.max_influences <= 2
    assert np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.diff(w, axis=1) <= 0), "influences sorted by decreasing weight"
    assert j.dtype == np.uint32 and j.max() < lod.bone_count
    t = lod.triangles
    assert t.dtype == np.uint32 and t.shape == (lod.triangle_count, 3) and t.max() < lod.vertex_count


def test_arrays_round_trip_and_give_the_same_lod(column):
    mesh, poses = column
    again = skinlod.Mesh.from_arrays(mesh.positions, mesh.triangles, mesh.joints, mesh.weights, mesh.bone_count)
    for name in ("positions", "triangles", "joints", "weights"):
        np.testing.assert_array_equal(getattr(again, name), getattr(mesh, name))
    same_poses = skinlod.Poses.from_arrays(poses.fit, poses.heldout)
    np.testing.assert_array_equal(same_poses.fit, poses.fit)
    a = skinlod.simplify(mesh, poses, triangles=800)
    b = skinlod.simplify(again, same_poses, triangles=800)
    for name in ("positions", "triangles", "joints", "weights"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_chain_levels_equal_separate_runs(column):
    mesh, poses = column
    chain = skinlod.simplify_chain(mesh, poses, [0.5, 0.2])
    assert [m.triangle_count for m in chain] == [
        skinlod.simplify(mesh, poses, ratio=r).triangle_count for r in (0.5, 0.2)
    ]
    np.testing.assert_array_equal(chain[1].positions, skinlod.simplify(mesh, poses, ratio=0.2).positions)


def test_evaluate_is_zero_for_identical_meshes_and_grows_with_simplification(column):
    mesh, poses = column
    same = skinlod.evaluate(mesh, mesh, poses)
    assert same["fit"]["rms"] == 0.0 and same["heldout"]["max"] == 0.0
    e = [skinlod.evaluate(mesh, skinlod.simplify(mesh, poses, ratio=r), poses)["heldout"]["rms"] for r in (0.5, 0.1)]
    assert 0.0 < e[0] < e[1]
    assert len(same["heldout"]["per_pose_rms"]) == 3
    assert skinlod.evaluate(mesh, mesh, skinlod.Poses.from_arrays(poses.fit))["heldout"] is None


def test_bad_input_raises_clear_errors(column, tmp_path):
    mesh, poses = column
    with pytest.raises(OSError, match="nothere.glb"):
        skinlod.load(tmp_path / "nothere.glb")
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"this is not a glTF file")
    with pytest.raises(ValueError, match="junk.glb: not a glTF file"):
        skinlod.load(junk)
    with pytest.raises(ValueError, match="method"):
        skinlod.simplify(mesh, poses, method="decimate")
    with pytest.raises(ValueError, match="ratio"):
        skinlod.simplify(mesh, poses, ratio=2.0)
    with pytest.raises(ValueError, match="not both"):
        skinlod.simplify(mesh, poses, ratio=0.5, triangles=10)
    p = np.zeros((3, 3))
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        skinlod.Mesh.from_arrays(np.zeros((3, 2)), np.zeros((1, 3), np.uint32), np.zeros((3, 1), np.uint32), np.ones((3, 1)))
    with pytest.raises(ValueError, match="vertex 1"):
        skinlod.Mesh.from_arrays(p, np.array([[0, 1, 2]], np.uint32), np.zeros((3, 1), np.uint32), np.array([[1.0], [0.0], [1.0]]))
    with pytest.raises(ValueError, match="triangle 0"):
        skinlod.Mesh.from_arrays(p, np.array([[0, 1, 7]], np.uint32), np.zeros((3, 1), np.uint32), np.ones((3, 1)))
    with pytest.raises(ValueError, match=r"\(poses, bones, 3, 4\)"):
        skinlod.Poses.from_arrays(np.zeros((2, 7, 4, 4)))


def test_a_file_goes_through(tmp_path, shared):
    src = shared / "Fox.glb"
    asset = skinlod.load(src)
    assert [p.kind for p in asset.parts] == ["skinned"]
    assert asset.clip_names == ["Survey", "Walk", "Run"]
    part = asset.parts[0]
    poses = asset.poses(part.index)
    assert len(poses.fit_labels) == 8 and poses.fit_labels[0] == "bind"
    lod = skinlod.simplify(part.mesh, poses, ratio=0.25)
    err = skinlod.evaluate(part.mesh, lod, poses)
    assert 0 < err["heldout"]["rms"] < 0.02
    out = tmp_path / "fox_lod.glb"
    asset.save(out, {part.index: lod})
    back = skinlod.load(out)
    assert back.parts[0].mesh.triangle_count == lod.triangle_count
    before = src.read_bytes()
    with pytest.raises((OSError, ValueError)):
        asset.save(src, {part.index: lod})
    assert src.read_bytes() == before



def _open_edges(meshes):
    """Edges of the meshes together, keyed by rest end points, not used by exactly two triangles."""
    count = {}
    for m in meshes:
        p = m.positions
        for t in m.triangles:
            for k in range(3):
                a, b = tuple(p[t[k]]), tuple(p[t[(k + 1) % 3]])
                key = (min(a, b), max(a, b))
                count[key] = count.get(key, 0) + 1
    return sum(1 for n in count.values() if n != 2)


def test_meshes_that_share_a_border_are_simplified_together(tmp_path, shared):
    asset = skinlod.load(shared / "RobotExpressive.glb")
    names = {p.name: p.index for p in asset.parts}
    hand = [names["HandR_1"], names["HandR_2"]]
    assert hand in asset.welded_groups()
    joined = asset.join(hand)
    assert joined.members == hand and len(joined.parts) == 2
    assert _open_edges([asset.parts[i].mesh for i in hand]) == 0
    poses = joined.poses()
    lod = skinlod.simplify(joined.mesh, poses, ratio=0.1, parts=joined.parts)
    pieces = joined.split(lod)
    assert [m.triangle_count for m in pieces] and all(m.triangle_count > 0 for m in pieces)
    assert sum(m.triangle_count for m in pieces) == lod.triangle_count
    assert _open_edges(pieces) == 0
    # One by one, the halves crack apart.
    apart = [skinlod.simplify(asset.parts[i].mesh, asset.poses(i), ratio=0.1) for i in hand]
    assert _open_edges(apart) > 0
    out = tmp_path / "robot_lod.glb"
    asset.save(out, dict(zip(hand, pieces)))
    back = skinlod.load(out)
    assert _open_edges([back.parts[i].mesh for i in hand]) == 0


def _stub_params(fn):
    """(name, default) pairs of a stub function's parameters, `self` left out (keyword-only
    ones and `**kwargs` after the others, as inspect.signature lists them)."""
    args = [a.arg for a in fn.args.args]
    defaults = [ast.literal_eval(d) for d in fn.args.defaults]
    defaults = [inspect.Parameter.empty] * (len(args) - len(defaults)) + defaults
    params = list(zip(args, defaults))
    for a, d in zip(fn.args.kwonlyargs, fn.args.kw_defaults):
        params.append((a.arg, inspect.Parameter.empty if d is None else ast.literal_eval(d)))
    if fn.args.kwarg:
        params.append((fn.args.kwarg.arg, inspect.Parameter.empty))
    return [(a, d) for a, d in params if a != "self"]


def _live_params(f):
    return [(p.name, p.default) for p in inspect.signature(f).parameters.values() if p.name != "self"]


def test_type_stubs_describe_the_module():
    """python/skinlod/__init__.pyi names every public function, class, method and property
    of the package, with the package's parameters and defaults."""
    stub = pathlib.Path(__file__).resolve().parents[1] / "python" / "skinlod" / "__init__.pyi"
    tree = ast.parse(stub.read_text())
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef) and not n.name.startswith("_")}
    public = {k for k in dir(skinlod) if not k.startswith("_") and not inspect.ismodule(getattr(skinlod, k))}
    assert public == set(funcs) | set(classes)
    for name, fn in funcs.items():
        assert _stub_params(fn) == _live_params(getattr(skinlod, name)), name
    for name, cls in classes.items():
        live = getattr(skinlod, name)
        members = {n.name: n for n in cls.body if isinstance(n, ast.FunctionDef)}
        assert {k for k in dir(live) if not k.startswith("_")} == set(members), name
        for m, fn in members.items():
            stub_property = any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list)
            live_property = inspect.isdatadescriptor(inspect.getattr_static(live, m))
            assert stub_property == live_property, f"{name}.{m}"
            if not stub_property:
                assert _stub_params(fn) == _live_params(getattr(live, m)), f"{name}.{m}"
