"""samples.h5 as Python reads it: every dataset of /samples one DataFrame
column (h5py), equal to samples.csv read with round-trip floats, in the
header's order. Run by ctest (Python.H5pyReadsSamplesH5):
    h5py_reads_samples.py DRIVEBY SCRATCH"""
import os
import shutil
import subprocess
import sys

try:
    import h5py
    import numpy as np
    import pandas as pd
except ImportError as e:  # ctest: skipped, not failed
    print("skipped:", e)
    sys.exit(77)

driveby, scratch = sys.argv[1], sys.argv[2]
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
study = os.path.join(scratch, "s.toml")
with open(study, "w") as f:
    f.write('[study]\nseed = 7\nsamples = 3\n[grid]\nspeeds_kmh = [144]\ntrack_classes = ["low"]\n'
            '[[grid.damage]]\nname = "healthy"\n[[grid.damage]]\nname = "d25"\n'
            'regions = [{ position = 22.5, severity = 0.25 }]\n[features]\nframes = 6\n'
            '[vehicle]\nmodel = "car10"\ncars = 1\n[track]\nmodel = "none"\n'
            '[output]\nfeatures = true\n')
for fmt in ("csv", "hdf5"):
    out = os.path.join(scratch, fmt)
    args = [driveby, "study", study, "--out", out, "--quiet", "--format", fmt]
    if fmt == "csv":  # features need HDF5: this run is refused, then run without them
        assert subprocess.run(args, capture_output=True).returncode == 2
        with open(study) as f:
            text = f.read().replace("features = true", "features = false")
        with open(study + ".csv.toml", "w") as f:
            f.write(text)
        args[2] = study + ".csv.toml"
    subprocess.run(args, check=True)

csv = pd.read_csv(os.path.join(scratch, "csv", "samples.csv"), float_precision="round_trip")
with h5py.File(os.path.join(scratch, "hdf5", "samples.h5"), "r") as f:
    n = f.attrs["rows_committed"]
    cols = {}
    for k, d in f["samples"].items():
        v = d.asstr()[:n] if d.dtype.kind == "O" else d[:n]
        fill = d.attrs.get("_FillValue")
        cols[k] = pd.arrays.IntegerArray(v, v == fill) if fill is not None else v
    h5 = pd.DataFrame(cols)
    mfcc = f["features/mfcc"]
    assert mfcc.shape == (6, 6, 48), mfcc.shape
    assert list(f["features/sample"][:]) == [0, 1, 2, 3, 4, 5]
    assert np.isfinite(mfcc[:]).all()
assert list(h5.columns) == list(csv.columns), (list(h5.columns), list(csv.columns))
for k in csv.columns:
    a, b = csv[k].to_numpy(), h5[k].to_numpy(dtype=csv[k].dtype)
    assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), k
print("samples.h5 == samples.csv, %d rows x %d columns" % csv.shape)
