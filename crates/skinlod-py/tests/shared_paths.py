"""Where the tests of the Python module find the checkout's CLI and the shared models, and
how they skip (or, under SKINLOD_REQUIRE_SHARED=1, fail) when a file is absent."""

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
SHARED = pathlib.Path(os.environ.get("SKINLOD_SHARED", ROOT.parent / "shared")) / "models"
CLI = ROOT / "target" / "release" / "skinlod"


def required(path, what):
    """`path`, or a skip when it is absent (a failure under SKINLOD_REQUIRE_SHARED=1, so a
    broken lookup cannot pass by skipping)."""
    if not path.exists():
        if os.environ.get("SKINLOD_REQUIRE_SHARED") == "1":
            pytest.fail(f"SKINLOD_REQUIRE_SHARED=1 but {what} {path} is missing")
        pytest.skip(f"no {what} at {path} (set SKINLOD_SHARED to the folder that holds models/)")
    return path
