"""Pose-aware LODs of skinned, animated meshes (Landreneau & Schaefer 2009).

The engine and the glTF layer with numpy arrays live in the extension `skinlod._skinlod`
(crates/skinlod-py/src), re-exported here unchanged: `skinlod.load`, `skinlod.simplify`,
`skinlod.Mesh`, ... A whole folder of models goes through `skinlod.batch(src, out, ...)`
(or `python -m skinlod.batch SRC -o OUT`), on this machine or on a Ray cluster, writing
what `skinlod batch` writes.
"""

from ._skinlod import *  # noqa: F401,F403  (every public name of the extension)
from ._skinlod import __version__  # noqa: F401

# The function shadows its submodule as an attribute of the package; the module stays
# importable as `skinlod.batch` through sys.modules (`python -m skinlod.batch` runs its
# __main__.py).
from .batch import batch  # noqa: E402,F401
