"""driveby from Python: the same engine as the ``driveby`` command line.

Every function calls the C++ code behind the matching command (see
docs/python.md): ``simulate`` and ``modes`` (``driveby simulate`` /
``driveby modes``), ``mfcc`` and ``di`` (``driveby mfcc`` / ``driveby di``),
``run_study`` (``driveby study``) and ``analyze`` (``driveby analyze``);
``load_study`` reads a study's output directory into pandas.

Bad input raises :class:`InputError` (a ``ValueError``) with the message the
command line prints; an argument of the wrong type raises ``TypeError``
naming the argument.
"""

from __future__ import annotations

import io
import json
import math
import numbers
import os
import warnings as _warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

import numpy as np

from . import _driveby
from ._driveby import InputError

InputError.__module__ = __name__  # shown as driveby.InputError

__all__ = [
    "InputError",
    "Simulation",
    "simulate",
    "modes",
    "mfcc",
    "di",
    "run_study",
    "load_study",
    "analyze",
    "__version__",
]

__version__ = _driveby.version


# ---------------------------------------------------------------- argument checks

def _real(func: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{func}(): {name} must be a number (got {type(value).__name__})")
    return float(value)


def _count(func: str, name: str, value: Any, lo: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{func}(): {name} must be an integer (got {type(value).__name__})")
    if value < lo:
        raise ValueError(f"{func}(): {name}={value}: must be at least {lo}")
    _below_2_64(func, name, value, lo)
    return int(value)


def _below_2_64(func: str, name: str, value: int, lo: int) -> None:
    # The compiled module takes counts as 64-bit integers; beyond them pybind11
    # would only say "Unable to cast Python instance to C++ type".
    if value >= 2**64:
        raise ValueError(f"{func}(): {name}={value}: must be in [{lo}, 2**64 - 1]")


def _text(func: str, name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{func}(): {name} must be a string (got {type(value).__name__})")
    return value


def _path(func: str, name: str, value: Any) -> str:
    if not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{func}(): {name} must be a path (str or os.PathLike, got {type(value).__name__})")
    return os.fspath(value)


def _signal(func: str, name: str, value: Any) -> np.ndarray:
    """A 1-D float64 array of finite numbers."""
    a = np.asarray(value)
    if a.dtype == object or a.dtype.kind not in "biuf":
        raise TypeError(f"{func}(): {name} must be an array of numbers (got dtype {a.dtype})")
    if a.ndim != 1:
        raise ValueError(f"{func}(): {name} must be a 1-D array of samples (got shape {a.shape})")
    a = np.ascontiguousarray(a, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{func}(): {name}[{i}] is {a[i]}: a signal must be finite "
                         f"({bad.size} such samples)")
    return a


def _sampling(func: str, fs: Any, t0: Any) -> tuple:
    fs = _real(func, "fs", fs)
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"{func}(): fs={fs}: the sampling frequency must be positive and finite (Hz)")
    t0 = _real(func, "t0", t0)
    if not math.isfinite(t0):
        raise ValueError(f"{func}(): t0={t0}: must be finite (s)")
    return fs, t0


def _feature_options(func: str, window, hop, start, frames, nfft, filters, fmax, mel, dct, noise, seed,
                     name) -> Dict[str, Any]:
    o: Dict[str, Any] = {"name": _text(func, "name", name)}
    for key, v, lo in (("window", window, 0), ("hop", hop, 0), ("frames", frames, 0), ("nfft", nfft, 0)):
        if v is not None:
            o[key] = _count(func, key, v, lo)
    o["start"] = _count(func, "start", start)
    o["filters"] = _count(func, "filters", filters)
    o["fmax"] = _real(func, "fmax", fmax)
    o["mel"] = _text(func, "mel", mel)
    o["dct"] = _text(func, "dct", dct)
    if noise is not None:
        o["noise"] = _real(func, "noise", noise)
    if seed is not None:
        o["seed"] = _count(func, "seed", seed)
        if o["seed"] >= 2**64:
            raise ValueError(f"{func}(): seed={seed}: must be below 2**64")
    return o


def _warn(messages: List[str]) -> None:
    for m in messages:
        _warnings.warn(m, RuntimeWarning, stacklevel=3)


def _config(func: str, config: Any) -> Any:
    if isinstance(config, dict):
        return config
    if not isinstance(config, (str, os.PathLike)):
        raise TypeError(f"{func}(): config must be a path (str or os.PathLike) or a dict with the TOML file's "
                        f"structure (got {type(config).__name__})")
    return os.fspath(config)


# ---------------------------------------------------------------- simulate, modes

@dataclass
class Simulation:
    """One crossing, as ``driveby simulate`` writes it.

    ``response`` maps each column of response.csv (``t``, ``x_front``, then the
    channels) to a float64 array with the same values; ``config`` is the
    resolved configuration (run.json's ``config``); ``run`` all of run.json.
    With ``[features]``: ``mfcc`` (frames x K, mfcc.csv's k columns),
    ``mfcc_names``, ``t_center`` and ``position`` per frame and, with a
    healthy reference, ``di`` (di.csv).
    """

    response: Dict[str, np.ndarray]
    config: Dict[str, Any]
    run: Dict[str, Any]
    warnings: List[str] = field(default_factory=list)
    mfcc: Optional[np.ndarray] = None
    mfcc_names: Optional[List[str]] = None
    t_center: Optional[np.ndarray] = None
    position: Optional[np.ndarray] = None
    di: Optional[np.ndarray] = None

    def frame(self):
        """The response as a pandas DataFrame (response.csv's columns)."""
        import pandas as pd

        return pd.DataFrame(self.response)


def simulate(config) -> Simulation:
    """Simulates one crossing (``driveby simulate``).

    ``config`` is a configuration file (path) or a dict with the TOML file's
    structure, e.g. ``{"vehicle": {"model": "moving_force"}, "bridge":
    {"span": 45}}``; a dict is read by the same strict reader (its messages
    name ``<dict>``; relative paths in it are taken from the current
    directory). Nothing is written.
    """
    r = _driveby.simulate(_config("simulate", config))
    _warn(r["warnings"])
    s = Simulation(response=r["response"], config=r["config"], run=r["run"], warnings=list(r["warnings"]))
    f = r.get("features")
    if f is not None:
        s.mfcc, s.mfcc_names, s.t_center, s.position = f["mfcc"], list(f["names"]), f["t_center"], f["position"]
        s.di = f.get("di")
    return s


def modes(config, count: int = 8):
    """Natural frequencies (``driveby modes``) as a DataFrame with modes.csv's
    columns: subsystem, mode, frequency_hz, description."""
    import pandas as pd

    count = _count("modes", "count", count, 1)
    if count > 200:
        raise ValueError(f"modes(): count={count}: must be in [1, 200]")
    rows = _driveby.modes(_config("modes", config), count)
    return pd.DataFrame(rows, columns=["subsystem", "mode", "frequency_hz", "description"])


# ---------------------------------------------------------------- mfcc, di

def mfcc(signal, fs, *, t0=0.0, window=None, hop=None, start=0, frames=None, nfft=None, filters=50, fmax=60.0,
         mel="adapted", dct="paper", noise=None, seed=None, name="signal"):
    """MFCC features of one signal (``driveby mfcc``).

    The options are the command's flags (``window`` is ``--window``, ...)
    with its defaults; ``fs`` is the sampling frequency (Hz) and ``t0`` the
    time of sample 0 (for the frame centres). Returns ``(coefficients,
    framing)``: a frames x K array (mfcc.csv's k columns) and a dict with
    start, window, hop, count, first_sample and t_center (mfcc.csv's column).
    """
    a = _signal("mfcc", "signal", signal)
    fs, t0 = _sampling("mfcc", fs, t0)
    o = _feature_options("mfcc", window, hop, start, frames, nfft, filters, fmax, mel, dct, noise, seed, name)
    c, framing, names, w = _driveby.mfcc(a, fs, t0, o)
    _warn(w)
    framing["names"] = list(names)
    return c, framing


def di(u, d, fs, *, t0=0.0, window=None, hop=None, start=0, frames=None, nfft=None, filters=50, fmax=60.0,
       mel="adapted", dct="paper", noise=None, seed=None, name="signal"):
    """Damage index per frame (Eq. 9) between a healthy record ``u`` and a
    test record ``d`` (``driveby di``), framed over the shorter one. Returns
    ``(di, framing)``."""
    ua = _signal("di", "u", u)
    da = _signal("di", "d", d)
    fs, t0 = _sampling("di", fs, t0)
    o = _feature_options("di", window, hop, start, frames, nfft, filters, fmax, mel, dct, noise, seed, name)
    values, framing, w = _driveby.di(ua, da, fs, t0, o)
    _warn(w)
    return values, framing


# ---------------------------------------------------------------- studies

def run_study(path, out, *, threads: int = 0, lanes: int = 0, resume: bool = False,
              progress: Optional[Callable[[dict], None]] = None, quiet: bool = True) -> dict:
    """Runs (or resumes) a Monte Carlo study into ``out`` (``driveby study``).

    The computation runs without the GIL; ``progress``, if given, is called
    after every committed batch with a dict (done, total, done_this_run,
    crossings, elapsed) on a worker thread holding the GIL. An exception it
    raises ends the calls and is raised when the study has stopped. Ctrl-C
    (SIGINT) or SIGTERM stops the study as it stops the command: the samples
    in flight are finished and written, and KeyboardInterrupt is raised with
    the way to resume. Returns the run's summary (samples committed,
    crossings, wall time, failures).
    """
    config = _path("run_study", "path", path)
    out = _path("run_study", "out", out)
    threads = _count("run_study", "threads", threads)
    lanes = _count("run_study", "lanes", lanes)
    if threads > 1024:
        raise ValueError(f"run_study(): threads={threads}: must be in [0, 1024] (0: every core)")
    if lanes > 64:
        raise ValueError(f"run_study(): lanes={lanes}: must be in [0, 64] (0: the study's or the SIMD width)")
    if not isinstance(resume, bool):
        raise TypeError(f"run_study(): resume must be True or False (got {type(resume).__name__})")
    if progress is not None and not callable(progress):
        raise TypeError(f"run_study(): progress must be callable (got {type(progress).__name__})")
    r = _driveby.run_study(config, out, threads, lanes, resume, bool(quiet), progress)
    if not r["complete"]:
        raise KeyboardInterrupt(
            f"study interrupted after {r['next']} of {r['total']} samples, all written in order to {out}; continue with "
            f"driveby.run_study({config!r}, {out!r}, resume=True) or `driveby study {config} --out {out} --resume`")
    return r


def _samples_h5(path: str):
    """samples.h5: the group /samples holds one 1-D dataset per samples.csv
    column (same names), in the order of the root attribute ``columns`` when
    it is there."""
    import h5py
    import pandas as pd

    with h5py.File(path, "r") as f:
        if "samples" not in f:
            raise InputError(f"{path}: no group /samples")
        g = f["samples"]
        names = list(g.keys())
        if "columns" in f.attrs:
            order = [c.decode() if isinstance(c, bytes) else str(c) for c in np.atleast_1d(f.attrs["columns"])]
            missing = [c for c in order if c not in g]
            if missing:
                raise InputError(f"{path}: the attribute 'columns' names {missing[0]!r}, which /samples lacks")
            names = order + [n for n in names if n not in order]
        data = {}
        for n in names:
            v = g[n][()]
            if v.dtype.kind in "SO":
                v = np.array([x.decode() if isinstance(x, bytes) else x for x in v], dtype=object)
            data[n] = v
    return pd.DataFrame(data)


def load_study(dir, *, scenarios: bool = True, source: str = "auto"):
    """A study's samples as a pandas DataFrame, one row per sample and frame
    (samples.csv's rows and columns, docs/studies.md).

    ``source``: ``"auto"`` reads samples.h5 when the directory has one, else
    samples.csv; ``"csv"`` or ``"h5"`` chooses. With ``scenarios`` (default)
    the scenario's columns of scenarios.csv are joined on ``scenario`` (as
    ``speed_kmh_nominal``, ``track_class``, ``damage``, ``regions``,
    ``severity``, ``position_damage``, ``length``); ``frame.attrs`` holds
    ``study`` (study.json) and ``scenarios`` (scenarios.csv as a DataFrame).
    """
    import pandas as pd

    d = _path("load_study", "dir", dir)
    if source not in ("auto", "csv", "h5"):
        raise ValueError(f"load_study(): source={source!r}: expected 'auto', 'csv' or 'h5'")
    h5 = os.path.join(d, "samples.h5")
    csv = os.path.join(d, "samples.csv")
    if source == "h5" or (source == "auto" and os.path.exists(h5)):
        if not os.path.exists(h5):
            raise InputError(f"{h5}: no such file")
        samples = _samples_h5(h5)
    else:
        if not os.path.exists(csv):
            raise InputError(f"{d}: no samples.csv (nor samples.h5): not a study's output directory")
        samples = pd.read_csv(csv, float_precision="round_trip")
    meta_path = os.path.join(d, "study.json")
    meta = {}
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            meta = json.load(f)
    scen_path = os.path.join(d, "scenarios.csv")
    scen = pd.read_csv(scen_path, float_precision="round_trip") if os.path.exists(scen_path) else None
    frame = samples
    if scenarios and scen is not None:
        renamed = scen.rename(columns={c: "scenario_" + c for c in scen.columns if c != "scenario"})
        frame = samples.merge(renamed, on="scenario", how="left", sort=False)
    frame.attrs["study"] = meta
    frame.attrs["scenarios"] = scen
    return frame


def analyze(dir, *, far=0.01, summary="max", score="di", tolerance=None, confidence=0.95, bootstrap=2000,
            pod=0.9, out=None) -> dict:
    """Detection statistics of a study (``driveby analyze``), computed by the
    same code, in memory: a dict of DataFrames named like the files the
    command writes (``"roc"`` for roc.csv, ``"auc"``, ``"thresholds"``,
    ``"pod"``, ...), plus ``"report"`` (report.json as a dict; figures
    "skipped") and ``"summary"`` (the printed text). With ``out`` the tables
    and report.json are also written there (no figures).
    """
    import pandas as pd

    o = {
        "dir": _path("analyze", "dir", dir),
        "far": _real("analyze", "far", far),
        "summary": _text("analyze", "summary", summary),
        "score": _text("analyze", "score", score),
        "confidence": _real("analyze", "confidence", confidence),
        "bootstrap": _count("analyze", "bootstrap", bootstrap),
        "pod": _real("analyze", "pod", pod),
    }
    if tolerance is not None:
        o["tolerance"] = _real("analyze", "tolerance", tolerance)
    if out is not None:
        o["out"] = _path("analyze", "out", out)
    files, report, text = _driveby.analyze(o)
    result: Dict[str, Any] = {}
    for name, data in files:
        key = name[:-4] if name.endswith(".csv") else name
        result[key] = pd.read_csv(io.BytesIO(data), float_precision="round_trip") if data.strip() else pd.DataFrame()
    result["report"] = report
    result["summary"] = text
    return result
