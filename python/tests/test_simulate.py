"""driveby.simulate / driveby.modes against `driveby simulate` / `driveby modes`."""
import copy
import json
import os
import subprocess
import sys
import tomllib

import numpy as np
import pandas as pd
import pytest

import driveby
from conftest import BINARY, QUICK, cli, read_csv, same_bits

FEATURES = """[features]
enabled = true
channel = "bridge_mid_acc"
window = 400
hop = 300
fmax = 40
"""


def test_response_equals_the_cli_bit_for_bit(tmp_path, write):
    cfg = write("quick.toml", QUICK)
    cli("simulate", cfg, "--out", tmp_path / "out", "--quiet")
    header, columns = read_csv(tmp_path / "out" / "response.csv")
    sim = driveby.simulate(cfg)
    assert list(sim.response) == header
    assert header[:2] == ["t", "x_front"]
    for name in header:
        assert same_bits(sim.response[name], columns[name]), name
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert sim.config == run["config"]
    assert sim.run["channels"] == run["channels"] and sim.run["steps"] == run["steps"]
    assert list(sim.frame().columns) == header


def test_features_equal_the_cli_mfcc_csv(tmp_path, write):
    # The whole passage (no duration): the default framing spans the bridge.
    cfg = write("features.toml", QUICK.replace("duration = 0.05\n", "") + FEATURES)
    cli("simulate", cfg, "--out", tmp_path / "out", "--quiet")
    header, columns = read_csv(tmp_path / "out" / "mfcc.csv")
    sim = driveby.simulate(cfg)
    assert header[3:] == sim.mfcc_names
    assert same_bits(sim.t_center, columns["t_center"])
    assert same_bits(sim.position, columns["position"])
    for k, name in enumerate(sim.mfcc_names):
        assert same_bits(sim.mfcc[:, k], columns[name]), name
    assert sim.di is None


def test_dict_config_equals_the_toml_file(write):
    cfg = write("quick.toml", QUICK)
    from_file = driveby.simulate(cfg)
    with open(cfg, "rb") as f:
        as_dict = tomllib.load(f)
    from_dict = driveby.simulate(as_dict)
    assert from_dict.config == from_file.config
    assert list(from_dict.response) == list(from_file.response)
    for name, values in from_file.response.items():
        assert same_bits(from_dict.response[name], values), name
    # numpy scalars and arrays are numbers and lists to the reader.
    d = copy.deepcopy(as_dict)
    d["bridge"]["span"] = np.int64(45)
    d["simulation"]["duration"] = np.float64(0.05)
    d["bridge"]["damage"] = [{"position": np.float32(22.5), "severity": np.array(0.2)}]
    assert same_bits(driveby.simulate(d).response["bridge_mid_acc"], from_file.response["bridge_mid_acc"])


def test_bad_dict_raises_naming_the_key():
    base = tomllib.loads(QUICK)
    bad = copy.deepcopy(base)
    bad["simulation"]["dt"] = 1
    with pytest.raises(ValueError) as e:
        driveby.simulate(bad)
    assert isinstance(e.value, driveby.InputError)
    msg = str(e.value)
    assert msg == "<dict>: key 'simulation.dt': must be in (0, 0.1] (got 1)", msg
    assert "(line" not in msg, "a dict has no lines: " + msg

    bad = copy.deepcopy(base)
    bad["bridge"]["spam"] = 1
    with pytest.raises(driveby.InputError, match=r"unknown key 'bridge\.spam'"):
        driveby.simulate(bad)

    bad = copy.deepcopy(base)
    bad["bridge"]["span"] = "45"  # a TOML string where a number belongs: the reader's message
    with pytest.raises(driveby.InputError, match=r"'bridge\.span'.*must be a number"):
        driveby.simulate(bad)

    bad = copy.deepcopy(base)
    bad["bridge"]["span"] = {1, 2}  # no TOML value at all
    with pytest.raises(TypeError, match=r"'bridge\.span'"):
        driveby.simulate(bad)

    with pytest.raises(TypeError, match="config"):
        driveby.simulate(42)


def test_bad_file_raises_the_cli_message(tmp_path, write):
    cfg = write("bad.toml", QUICK.replace("duration = 0.05", "duration = 0.05\ndt = 1"))
    r = cli("simulate", cfg, "--out", tmp_path / "out", check=False)
    assert r.returncode == 2
    with pytest.raises(driveby.InputError) as e:
        driveby.simulate(cfg)
    assert r.stderr.strip() == "driveby simulate: error: " + str(e.value)


def test_modes_equal_the_cli(tmp_path, write):
    cfg = write("quick.toml", QUICK)
    cli("modes", cfg, "--out", tmp_path, "--count", 3)
    expected = pd.read_csv(tmp_path / "modes.csv", float_precision="round_trip")
    got = driveby.modes(cfg, count=3)
    pd.testing.assert_frame_equal(got, expected, check_exact=True)
    with pytest.raises(ValueError, match="count"):
        driveby.modes(cfg, count=0)
    with pytest.raises(TypeError, match="count"):
        driveby.modes(cfg, count="3")


def test_kernel_invalid_argument_is_a_value_error(tmp_path, write):
    # An instruction set this process cannot use stops every command (exit 2)
    # with std::invalid_argument; the module raises it as InputError.
    cfg = write("quick.toml", QUICK)
    env = dict(os.environ, DRIVEBY_SIMD="sse9")
    r = subprocess.run([BINARY, "simulate", str(cfg), "--out", str(tmp_path / "out")], env=env,
                       capture_output=True, text=True)
    assert r.returncode == 2
    code = ("import driveby\ntry:\n    driveby.simulate(%r)\nexcept driveby.InputError as e:\n"
            "    assert isinstance(e, ValueError)\n    print(e)\n" % str(cfg))
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert r.stderr.strip() == "driveby simulate: error: " + p.stdout.strip()
