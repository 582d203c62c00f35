"""Shared pieces of the Python tests: the driveby binary built beside the
module (DRIVEBY_BINARY, set by ctest), the tiny models of the command-line
tests, and CSV reading that keeps every bit."""
import os
import subprocess
import sys

import numpy as np
import pytest

SOURCE_DIR = os.environ.get("DRIVEBY_SOURCE_DIR",
                            os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
BINARY = os.environ.get("DRIVEBY_BINARY", os.path.join(SOURCE_DIR, "build", "bin", "driveby"))

# tests/test_cli_simulate.cpp's quick model: a moving force over the bare
# bridge for 0.05 s, with a damaged region.
QUICK = """[simulation]
duration = 0.05
[vehicle]
model = "moving_force"
speed_kmh = 144
[track]
model = "none"
[bridge]
span = 45
mesh = 0.6
[[bridge.damage]]
position = 22.5
severity = 0.2
"""

# tests/test_cli_study.cpp's tiny study.
def tiny_study(samples=5):
    return (f"[study]\nseed = 7\nsamples = {samples}\n"
            "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
            "[[grid.damage]]\nname = \"healthy\"\n"
            "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 22.5, severity = 0.25 }]\n"
            "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
            "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
            "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n")


def cli(*args, check=True):
    """Runs the driveby binary; returns the CompletedProcess."""
    if not os.access(BINARY, os.X_OK):
        pytest.skip(f"{BINARY} not built")
    r = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def read_csv(path):
    """(header, float64 columns) of a numeric CSV; Python's float() parses
    the shortest round-trip text back to the very same double."""
    with open(path) as f:
        header = f.readline().rstrip("\n").split(",")
        rows = [[float(x) if x != "" else np.nan for x in line.rstrip("\n").split(",")] for line in f]
    data = np.array(rows, dtype=np.float64).reshape(len(rows), len(header))
    return header, {h: data[:, i] for i, h in enumerate(header)}


def same_bits(a, b):
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.fixture
def write(tmp_path):
    def _write(name, text):
        p = tmp_path / name
        p.write_text(text)
        return p
    return _write


def python_subprocess(code, **kw):
    """`/usr/bin/python3 -c code` with this process's PYTHONPATH (the build tree)."""
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ), **kw)
