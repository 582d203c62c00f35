"""Hostile arguments to the Python module (issue 29): configurations that
contain themselves or nest without end, and integers beyond 64 bits. Each
must raise an exception naming the key or the argument, never crash the
interpreter (the recursion ones run in a child interpreter, so that a crash
is a failed test, not a dead test run)."""
import os
import subprocess
import sys

import numpy as np
import pytest

import driveby
from conftest import QUICK


def _child(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-c", "import driveby, tomllib\n" + code], capture_output=True, text=True,
                          env=env, timeout=120)


@pytest.mark.parametrize("code, expected", [
    ("b = {'span': 45}\nb['self'] = b\n"
     "try:\n    driveby.simulate({'bridge': b})\nexcept ValueError as e:\n    print(e)\n",
     "config key 'bridge.self': the dict contains itself"),
    ("c = tomllib.loads(" + repr(QUICK) + ")\nl = [1]\nl.append(l)\nc['bridge']['damping_modes'] = l\n"
     "try:\n    driveby.simulate(c)\nexcept ValueError as e:\n    print(e)\n",
     "config key 'bridge.damping_modes[2]': the list contains itself"),
    ("d = x = {}\nfor _ in range(20000):\n    x['a'] = {}\n    x = x['a']\n"
     "try:\n    driveby.simulate({'bridge': d})\nexcept ValueError as e:\n    print(e)\n",
     "config key 'bridge.a.a.a"),
    ("l = x = []\nfor _ in range(20000):\n    x.append([])\n    x = x[0]\n"
     "try:\n    driveby.simulate({'bridge': {'damping_modes': l}})\nexcept ValueError as e:\n    print(e)\n",
     "nest deeper than 32 levels"),
])
def test_a_config_that_holds_itself_or_nests_without_end_raises(code, expected):
    r = _child(code)
    assert r.returncode == 0, f"the interpreter died ({r.returncode}): {r.stderr[-2000:]}"
    assert expected in r.stdout, r.stdout + r.stderr


def test_integers_beyond_64_bits_name_the_argument_and_its_range():
    signal = np.sin(np.arange(4000) * 0.05)
    for key in ("frames", "start", "window"):
        with pytest.raises(ValueError, match=rf"{key}=18446744073709551616: must be in \[0, 2\*\*64 - 1\]"):
            driveby.mfcc(signal, 1000.0, **{key: 2**64})
    with pytest.raises(ValueError, match=r"bootstrap=36893488147419103232: must be in \[0, 2\*\*64 - 1\]"):
        driveby.analyze("/nonexistent", bootstrap=2**65)
