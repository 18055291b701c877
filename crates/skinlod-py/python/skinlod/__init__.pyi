"""Type stubs for the skinlod package (pose-aware LODs of skinned meshes): the extension
`skinlod._skinlod` it re-exports, and `batch` (skinlod/batch/).

Kept by hand next to src/lib.rs; tests/test_skinlod.py checks that the names and parameters
here are the package's.

Defaults written `...` are the library's, kept in one place there (skinlod-gltf's
`PoseOptions::default()` and `LodOptions::default()`), shared with the `skinlod` CLI:
`frames` 30 per clip, `fit_poses` 8 (the bind pose included), `max_influences` 4,
`ratios` [0.5, 0.25, 0.1]; `samples=None` is the report's default budget (2000 per pose, each pose
its own points, at most 10 per triangle of a mesh), a number is used as given. `max_influences=0` means as many as a glTF file
carries (8), everywhere, so that every LOD can be saved; more than 8 cannot be written.
"""

from os import PathLike
from pathlib import Path
from typing import Literal, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike[str]]
_Method = Literal["articulated", "decoro", "mohr", "static"]
_Seams = Literal["price", "keep"]

class Mesh:
    """A skinned triangle mesh in bind space: what `simplify` takes and returns."""

    @staticmethod
    def from_arrays(
        positions: npt.ArrayLike,
        triangles: npt.ArrayLike,
        joints: npt.ArrayLike,
        weights: npt.ArrayLike,
        bone_count: Optional[int] = None,
    ) -> Mesh:
        """Positions (n, 3), triangles (m, 3), joints and weights (n, k); `bone_count`
        defaults to the largest joint index plus one."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """Rest positions, (n, 3)."""
    @property
    def triangles(self) -> npt.NDArray[np.uint32]:
        """Triangles as vertex indices, (m, 3)."""
    @property
    def joints(self) -> npt.NDArray[np.uint32]:
        """Joint indices, (n, k), sorted by decreasing weight; unused slots are 0."""
    @property
    def weights(self) -> npt.NDArray[np.float64]:
        """Weights, (n, k), matching `joints`; each row sums to 1."""
    @property
    def bone_count(self) -> int: ...
    @property
    def triangle_count(self) -> int: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def max_influences(self) -> int:
        """The largest number of nonzero influences on a vertex."""

class Poses:
    """Fit (example) and held-out poses: per pose, a 3x4 skin matrix per bone."""

    @staticmethod
    def from_arrays(fit: npt.ArrayLike, heldout: Optional[npt.ArrayLike] = None) -> Poses:
        """Poses from arrays shaped (poses, bones, 3, 4)."""
    @property
    def fit(self) -> npt.NDArray[np.float64]:
        """Fit poses, (poses, bones, 3, 4)."""
    @property
    def heldout(self) -> npt.NDArray[np.float64]:
        """Held-out poses, (poses, bones, 3, 4)."""
    @property
    def fit_labels(self) -> list[str]: ...
    @property
    def heldout_labels(self) -> list[str]: ...
    @property
    def synthetic(self) -> bool:
        """True when the poses were generated from the skeleton (no usable clip)."""

class Part:
    """One glTF mesh of a loaded file."""

    @property
    def index(self) -> int:
        """Index of the glTF mesh (the key for `Asset.save`)."""
    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> Literal["skinned", "rigid"]: ...
    @property
    def primitives(self) -> int:
        """Number of glTF primitives combined in it."""
    @property
    def mesh(self) -> Mesh: ...

class Asset:
    """A loaded .glb or .gltf."""

    @property
    def parts(self) -> list[Part]: ...
    @property
    def path(self) -> Path: ...
    @property
    def clip_names(self) -> list[str]: ...
    @property
    def warnings(self) -> list[str]: ...
    def poses(
        self,
        part: int,
        frames: int = ...,
        fit_poses: int = ...,
        clips: Optional[Sequence[str]] = None,
        all_frames: bool = False,
    ) -> Poses:
        """Part `part`'s poses sampled from the file's clips, as `skinlod simplify` does."""
    def welded_groups(self) -> list[list[int]]:
        """Meshes to simplify together because they share a border (most meshes alone)."""
    def join(self, members: Sequence[int]) -> Joined:
        """The meshes `members` welded into one, to simplify together."""
    def save(self, path: _Path, lods: dict[int, Mesh]) -> list[str]:
        """Writes a .glb with the meshes in `lods` (glTF mesh index -> Mesh) replaced."""
    def simplify(
        self,
        path: _Path,
        ratio: Optional[float] = None,
        triangles: Optional[int] = None,
        method: _Method = "articulated",
        max_influences: int = ...,
        max_error: Optional[float] = None,
        frames: int = ...,
        fit_poses: int = ...,
        clips: Optional[Sequence[str]] = None,
        all_frames: bool = False,
        separate_meshes: bool = False,
        samples: Optional[int] = None,
        seams: _Seams = "price",
        refit: bool = True,
    ) -> _SimplifyReport:
        """Writes one LOD of the whole file to `path`, byte for byte what `skinlod simplify`
        writes with the same options (welded meshes together, rigid meshes static, `ratio`
        of every mesh or `triangles` of the file, default 0.5; `max_error` alone simplifies
        as far as the bound allows); returns `skinlod simplify --json`'s report without
        `seconds` (its `timings` without `load`)."""
    def lods(
        self,
        dir: _Path,
        ratios: Sequence[float] = ...,
        method: _Method = "articulated",
        max_influences: int = ...,
        max_error: Optional[float] = None,
        frames: int = ...,
        fit_poses: int = ...,
        clips: Optional[Sequence[str]] = None,
        all_frames: bool = False,
        separate_meshes: bool = False,
        samples: Optional[int] = None,
        seams: _Seams = "price",
        refit: bool = True,
    ) -> _LodsReport:
        """Writes a LOD chain of the whole file into `dir` (created if missing), level i as
        `<stem>_lod<i>.glb`, each a further simplification of the last: byte for byte what
        `skinlod lods` writes with the same options; returns `skinlod lods --json`'s report
        without `seconds` (its `timings` without `load`)."""

class Joined:
    """Meshes that share a border welded into one (`Asset.join`): simplify `mesh` with
    `parts=parts` and `split` the LOD back into the members' meshes, so the border stays
    closed."""
    @property
    def members(self) -> list[int]:
        """The glTF mesh indices joined."""
    @property
    def mesh(self) -> Mesh:
        """The welded mesh."""
    @property
    def parts(self) -> list[tuple[int, int]]:
        """Each member's triangle groups `(start, end)`, for `simplify(parts=...)`."""
    def poses(
        self,
        frames: int = ...,
        fit_poses: int = ...,
        clips: Optional[Sequence[str]] = None,
        all_frames: bool = False,
    ) -> Poses:
        """The members' poses, sampled as `Asset.poses` does."""
    def split(self, lod: Mesh) -> list[Mesh]:
        """Each member's share of `lod`, in member order, for `Asset.save`."""

class _Errors(TypedDict):
    rms: float
    max: float
    worst_rms: float
    per_pose_rms: list[float]

class _Report(TypedDict):
    fit: Optional[_Errors]
    heldout: Optional[_Errors]

def load(
    path: _Path,
    normals: Literal["auto", "keep", "rebuild"] = "auto",
    crease_angle: Optional[float] = None,
    allow_outside_paths: bool = False,
) -> Asset:
    """Loads a .glb or .gltf. External buffers and images are read only inside the model's
    folder (and only regular files) unless `allow_outside_paths`."""

def simplify(
    mesh: Mesh,
    poses: Optional[Poses] = None,
    ratio: Optional[float] = None,
    triangles: Optional[int] = None,
    method: _Method = "articulated",
    max_influences: int = ...,
    max_error: Optional[float] = None,
    parts: Optional[Sequence[tuple[int, int]]] = None,
    seams: _Seams = "price",
    refit: bool = True,
) -> Mesh:
    """Simplifies `mesh` against the fit poses of `poses` to `ratio` or `triangles`;
    `parts` (e.g. `Joined.parts`) share the budget, each kept at its share where it can,
    and where one is held up the others stop where they are no worse than simplified alone.
    `seams="price"` lets collapses cross UV seams and remove their junctions, charged for
    the texture that slides; `"keep"` moves seams only along themselves. `refit` (default
    on) refits the articulated method's positions to the original surface in the fit poses
    once the collapses are done."""

def simplify_chain(
    mesh: Mesh,
    poses: Optional[Poses],
    ratios: Sequence[float],
    method: _Method = "articulated",
    max_influences: int = ...,
    parts: Optional[Sequence[tuple[int, int]]] = None,
    seams: _Seams = "price",
    refit: bool = True,
) -> list[Mesh]:
    """A LOD chain in one pass: one mesh per ratio, each a further simplification."""

def evaluate(original: Mesh, simplified: Mesh, poses: Poses, samples: int = 20000) -> _Report:
    """Pose-aware error of `simplified` against `original`, as fractions of the diagonal."""

def column(resolution: float = 1.0, heldout: int = 8) -> tuple[Mesh, Poses]:
    """The built-in column (114,688 triangles at resolution 1, 7 bones)."""

def creature(resolution: float = 1.0, heldout: int = 8) -> tuple[Mesh, Poses]:
    """The built-in creature (197,504 triangles at resolution 1, 60 bones)."""

class _BatchSummary(TypedDict, total=False):
    files: int
    ok: int
    skipped: int
    failed: int
    manifest: str
    report: str
    jobs: int
    threads_per_job: int
    seconds: float
    ray_nodes: dict[str, int]

def batch(
    src: _Path,
    out: _Path,
    *,
    ratios: Optional[Union[Sequence[float], str]] = None,
    ratio: Optional[float] = None,
    jobs: Optional[int] = None,
    timeout: Optional[float] = None,
    max_memory: Optional[Union[int, str]] = None,
    ray: Optional[Union[str, bool]] = None,
    progress: bool = True,
    **options: object,
) -> _BatchSummary:
    """Every .glb/.gltf under `src` simplified into `out` as `skinlod batch` does (same
    files, same manifest.jsonl), locally (`jobs` processes) or on the Ray cluster at `ray`;
    `options` are the CLI's by flag name (`method`, `max_influences`, `frames`, ...). A file
    that fails (its error, `timeout` seconds, `max_memory` bytes or "2G") fails alone, in the
    manifest; returns the counts, paths and seconds (`ray_nodes`: files per Ray node)."""

class _ErrorPair(TypedDict):
    rms: float
    max: float

class _PrimitiveReport(TypedDict):
    primitive: int
    material: Optional[int]
    triangles_in: int
    triangles_out: int
    max_influences: int
    rebuilt_normals: Optional[float]
    fit: Optional[_ErrorPair]
    heldout: Optional[_ErrorPair]

class _MeshReport(TypedDict):
    mesh: int
    name: str
    kind: Literal["skinned", "rigid"]
    method: _Method
    simplified_with: list[int]
    primitives: list[_PrimitiveReport]
    triangles_in: int
    triangles_out: int
    max_influences: int
    fit_poses: int
    heldout_poses: int
    synthetic_poses: bool
    fit: Optional[_ErrorPair]
    heldout: Optional[_ErrorPair]

class _WeldReport(TypedDict):
    meshes: list[int]
    triangles_in: int
    triangles_out: int
    fit: Optional[_ErrorPair]
    heldout: Optional[_ErrorPair]

class _Timings(TypedDict):
    """Seconds per stage of the run."""
    poses: float
    simplify: float
    report: float
    write: float

class _SimplifyReport(TypedDict):
    input: str
    output: str
    triangles_in: int
    triangles_out: int
    max_influences: int
    method: _Method
    fit_poses: int
    heldout_poses: int
    fit: Optional[_ErrorPair]
    heldout: Optional[_ErrorPair]
    timings: _Timings
    parts: list[_MeshReport]
    groups: list[_WeldReport]
    warnings: list[str]

class _LodReport(TypedDict):
    ratio: float
    output: str
    triangles_out: int
    max_influences: int
    fit: Optional[_ErrorPair]
    heldout: Optional[_ErrorPair]
    parts: list[_MeshReport]
    groups: list[_WeldReport]

class _LodsReport(TypedDict):
    input: str
    output_dir: str
    triangles_in: int
    method: _Method
    max_influences: int
    fit_poses: int
    heldout_poses: int
    timings: _Timings
    lods: list[_LodReport]
    warnings: list[str]
