"""driveby.mfcc / driveby.di against `driveby mfcc` / `driveby di`, and the
checks of numpy input."""
import numpy as np
import pytest

import driveby
from conftest import cli, read_csv, same_bits

FS = 2000.0


def record(n=4000, tone=0.0):
    t = np.arange(n) / FS
    return (np.sin(2 * np.pi * 3.0 * t) + 0.3 * np.sin(2 * np.pi * 17.0 * t)
            + 0.01 * np.sin(2 * np.pi * 41.0 * t * t) + tone * np.sin(2 * np.pi * 9.0 * t))


def write_signal(path, a):
    with open(path, "w") as f:
        f.write("a\n")
        for x in a:
            f.write(repr(float(x)) + "\n")  # shortest round-trip text: the same double back
    return path


@pytest.mark.parametrize("flags", [
    {},
    {"window": 400, "hop": 200},
    {"frames": 10, "fmax": 100.0, "filters": 30, "mel": "standard", "dct": "ortho"},
    {"noise": 0.05, "seed": 11, "start": 7},
])
def test_mfcc_equals_the_cli_bit_for_bit(tmp_path, flags):
    a = record()
    sig = write_signal(tmp_path / "s.csv", a)
    args = [f"--{k}={v}" for k, v in flags.items()]
    cli("mfcc", sig, "--column", "a", "--fs", "2000", "--out", tmp_path / "m.csv", *args)
    header, cols = read_csv(tmp_path / "m.csv")
    c, framing = driveby.mfcc(a, FS, **flags)
    assert header[2:] == framing["names"]
    assert c.shape == (len(cols["frame"]), len(header) - 2)
    assert framing["count"] == c.shape[0]
    assert same_bits(framing["t_center"], cols["t_center"])
    for k, name in enumerate(header[2:]):
        assert same_bits(c[:, k], cols[name]), name


def test_di_equals_the_cli_bit_for_bit(tmp_path):
    u, d = record(), record(3900, tone=0.2)
    fu = write_signal(tmp_path / "u.csv", u)
    fd = write_signal(tmp_path / "d.csv", d)
    cli("di", fu, fd, "--column", "a", "--fs", "2000", "--noise", "0.02", "--seed", "5", "--out", tmp_path / "di.csv")
    _, cols = read_csv(tmp_path / "di.csv")
    values, framing = driveby.di(u, d, FS, noise=0.02, seed=5)
    assert same_bits(values, cols["di"])
    assert same_bits(framing["t_center"], cols["t_center"])


def test_bad_options_raise_the_cli_message(tmp_path):
    a = record()
    sig = write_signal(tmp_path / "s.csv", a)
    r = cli("mfcc", sig, "--column", "a", "--fs", "2000", "--fmax", "1500", check=False)
    assert r.returncode == 2
    with pytest.raises(driveby.InputError) as e:
        driveby.mfcc(a, FS, fmax=1500, name="a")
    # The CLI names the file, the module the argument; the rest is the same.
    cli_msg = r.stderr.strip().removeprefix("driveby mfcc: error: ")
    assert "--fmax 1500" in str(e.value)
    assert cli_msg.replace(str(sig), "a") == str(e.value)
    with pytest.raises(driveby.InputError, match="--noise needs --seed"):
        driveby.mfcc(a, FS, noise=0.05)
    with pytest.raises(driveby.InputError, match="--mel 'bark'"):
        driveby.mfcc(a, FS, mel="bark")


def test_numpy_input_checks():
    a = record()
    with pytest.raises(TypeError, match="fs must be a number"):
        driveby.mfcc(a, "2000")
    with pytest.raises(TypeError, match="fmax must be a number"):
        driveby.mfcc(a, FS, fmax="60")
    with pytest.raises(TypeError, match="window must be an integer"):
        driveby.mfcc(a, FS, window=400.0)
    with pytest.raises(ValueError, match=r"window=-4"):
        driveby.mfcc(a, FS, window=-4)
    with pytest.raises(ValueError, match=r"fs=0.0"):
        driveby.mfcc(a, 0)
    with pytest.raises(ValueError, match=r"signal must be a 1-D array.*\(2, 2000\)"):
        driveby.mfcc(a.reshape(2, 2000), FS)
    with pytest.raises(TypeError, match="signal must be an array of numbers"):
        driveby.mfcc(["1", "2", "3"], FS)
    b = a.copy()
    b[17] = np.nan
    with pytest.raises(ValueError, match=r"signal\[17\] is nan"):
        driveby.mfcc(b, FS)
    with pytest.raises(ValueError, match=r"d\[17\] is nan"):
        driveby.di(a, b, FS)
    b[17] = 1e300  # finite but beyond the kernels' bound: the engine's own check
    with pytest.raises(driveby.InputError, match=r"signal\[17\]: 1e\+300 is beyond"):
        driveby.mfcc(b, FS)
    # Lists and integer arrays are signals too.
    c, _ = driveby.mfcc(list(a), FS)
    assert same_bits(c, driveby.mfcc(a, FS)[0])
