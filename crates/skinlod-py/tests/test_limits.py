"""`max_error` and `max_influences` through the Python API on a real character (CesiumMan:
4,672 triangles, float weights, up to 4 influences per vertex)."""
import os
import pathlib

import numpy as np
import pytest

import skinlod

SHARED = pathlib.Path(os.environ.get("SKINLOD_SHARED", pathlib.Path(__file__).resolve().parents[4] / "shared")) / "models"

BOUNDS = (0.02, 0.005, 0.001, 0.0002)
METHODS = ("static", "mohr", "articulated")


def shared(name):
    """The shared model `name`: skipped when the models are absent, a failure instead under
    SKINLOD_REQUIRE_SHARED=1 (so a broken lookup cannot pass by skipping)."""
    path = SHARED / name
    if not path.is_file():
        if os.environ.get("SKINLOD_REQUIRE_SHARED") == "1":
            pytest.fail(f"SKINLOD_REQUIRE_SHARED=1 but {path} is missing")
        pytest.skip(f"no shared models at {SHARED}")
    return path


@pytest.fixture(scope="module")
def cesium():
    asset = skinlod.load(shared("CesiumMan.glb"))
    part = asset.parts[0]
    return asset, part, asset.poses(part.index)


def same(a, b):
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ("positions", "triangles", "joints", "weights"))


def test_tighter_bounds_keep_more_triangles_and_the_error_stays_under_them(cesium):
    """max_error alone: triangle counts never fall as the bound tightens and grow at most
    steps; the measured fit error stays under the bound: fit RMS <= bound, fit max <= 8 x
    bound (the bound caps each collapse's quadric RMS, so the mean surface distance sits well
    under it; measured, 2,000 samples, at 0.02 ... 0.0002: 124, 414, 1,618, 3,172 triangles,
    fit RMS 0.43 0.34 0.15 0.06 x and fit max 2.5 2.8 2.3 2.0 x the bound)."""
    _, part, poses = cesium
    counts = []
    for b in BOUNDS:
        lod = skinlod.simplify(part.mesh, poses, max_error=b)
        fit = skinlod.evaluate(part.mesh, lod, poses, samples=2000)["fit"]
        assert fit["rms"] <= b, (b, lod.triangle_count, fit["rms"])
        assert fit["max"] <= 8 * b, (b, lod.triangle_count, fit["max"])
        counts.append(lod.triangle_count)
    assert counts == sorted(counts), counts
    assert sum(x < y for x, y in zip(counts, counts[1:])) >= 2, counts
    assert counts[0] < part.mesh.triangle_count // 10, counts


def test_ratio_with_max_error_stops_at_whichever_comes_first(cesium):
    """A ratio and a bound together give exactly the mesh of whichever stops first alone
    (the bound alone keeps 1,618 of 4,672: above a 0.3 ratio, below a 0.5 one)."""
    _, part, poses = cesium
    bound = skinlod.simplify(part.mesh, poses, max_error=0.001)
    assert 0.3 * 4672 < bound.triangle_count < 0.5 * 4672, bound.triangle_count
    assert same(skinlod.simplify(part.mesh, poses, ratio=0.3, max_error=0.001), bound)
    ratio = skinlod.simplify(part.mesh, poses, ratio=0.5)
    assert same(skinlod.simplify(part.mesh, poses, ratio=0.5, max_error=0.001), ratio)


@pytest.mark.parametrize("method", METHODS)
def test_limits_1_2_3_hold_through_save_and_load(cesium, method, tmp_path):
    """Limits 1, 2, 3 bind on a 4-influence input for every method: the LOD has exactly that
    many influences at most, weights on the simplex, and the saved file loads back with the
    same limit."""
    asset, part, poses = cesium
    assert part.mesh.max_influences == 4
    for limit in (1, 2, 3):
        lod = skinlod.simplify(part.mesh, poses, ratio=0.2, method=method, max_influences=limit)
        assert lod.max_influences == limit, (method, limit)
        w = lod.weights
        assert np.all((w > 0).sum(axis=1) <= limit)
        np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
        out = tmp_path / f"{method}-{limit}.glb"
        asset.save(out, {part.index: lod})
        back = skinlod.load(out).parts[0].mesh
        assert back.triangle_count == lod.triangle_count
        assert back.max_influences == limit, (method, limit)
        np.testing.assert_allclose(back.weights.sum(axis=1), 1.0, atol=1e-6)


def test_a_limit_at_or_above_what_is_used_changes_nothing(cesium):
    """static and mohr carry endpoint weights, so any limit >= the input's 4 (and 0,
    unlimited here) gives the same mesh. articulated solves over the union of both endpoints'
    bones, which outgrows 4: the limit 4 binds, and only a limit at or above every union
    changes nothing (8 and 16 equal unlimited, which uses 5 to 8). At limit 1 articulated
    has no weights to optimise and gives mohr's mesh: byte for byte with kept seams and
    without the articulated method's final refit of the positions (mohr has none). (With
    priced seams, the default, the two differ on CesiumMan, most likely because a seam price
    changes when a neighbour collapses: mohr's queue orders such an entry by the cost it had
    when pushed, articulated's solves it when it comes to the front; issue 14's note.)"""
    _, part, poses = cesium

    def run(method, limit):
        return skinlod.simplify(part.mesh, poses, ratio=0.2, method=method, max_influences=limit)

    for method in ("static", "mohr"):
        at_input = run(method, 4)
        assert at_input.max_influences == 4
        for limit in (5, 8, 0):
            assert same(run(method, limit), at_input), (method, limit)
    free = run("articulated", 0)
    assert 4 < free.max_influences <= 8, free.max_influences
    for limit in (8, 16):
        assert same(run("articulated", limit), free), limit
    assert not same(run("articulated", 4), free)
    def kept(method):
        return skinlod.simplify(part.mesh, poses, ratio=0.2, method=method, max_influences=1, seams="keep", refit=False)

    assert same(kept("articulated"), kept("mohr"))
