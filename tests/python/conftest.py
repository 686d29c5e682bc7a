"""Fixtures of the Python package's tests: the shared test data, the CLI, one Pipeline and one
prepared London pair for the session.

The shared data folder is $FACETWEEN_SHARED, else the build's default (FACETWEEN_SHARED_DEFAULT,
set by CTest), else ../shared beside the project. Outside CI a test whose data is absent is
skipped with a message; under CI=true it fails.
"""

import os
import subprocess
from pathlib import Path

import pytest

import facetween as ft

ROOT = Path(__file__).resolve().parents[2]


def _shared_dir():
    for candidate in (os.environ.get("FACETWEEN_SHARED"), os.environ.get("FACETWEEN_SHARED_DEFAULT"),
                      ROOT.parent / "shared"):
        if candidate and Path(candidate, "faces").is_dir():
            return Path(candidate)
    return None


def missing(what):
    """Data the test needs is absent: a failure under CI=true, else a skip."""
    message = f"test data missing: {what}"
    if os.environ.get("CI") == "true":
        pytest.fail(message + " (CI=true: missing data is a failure)")
    pytest.skip(message)


@pytest.fixture(scope="session")
def shared():
    path = _shared_dir()
    if path is None:
        missing("the shared data folder ($FACETWEEN_SHARED or ../shared)")
    return path


@pytest.fixture(scope="session")
def london(shared):
    a = shared / "faces" / "pairs" / "london_001_neutral.jpg"
    b = shared / "faces" / "pairs" / "london_001_smile.jpg"
    if not (a.is_file() and b.is_file()):
        missing(f"{a} and {b}")
    return a, b


@pytest.fixture(scope="session")
def london_005(shared):
    a = shared / "faces" / "pairs" / "london_005_neutral.jpg"
    b = shared / "faces" / "pairs" / "london_005_smile.jpg"
    if not (a.is_file() and b.is_file()):
        missing(f"{a} and {b}")
    return a, b


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("FACETWEEN_CLI") or str(ROOT / "build" / "bin" / "facetween")
    if not Path(path).is_file():
        missing(f"the facetween command line ({path}; set FACETWEEN_CLI)")
    return path


@pytest.fixture(scope="session")
def pipe():
    try:
        return ft.Pipeline()
    except ft.ModelError as e:
        missing(f"the model or the landmark predictor ({e})")


@pytest.fixture(scope="session")
def pair(pipe, london):
    return pipe.prepare(*london)


def run_cli(cli, *args):
    return subprocess.run([cli, *map(str, args)], capture_output=True, text=True, check=False)
