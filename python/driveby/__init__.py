"""driveby from Python: the same engine as the ``driveby`` command line.

Every function calls the C++ code behind the matching command (see
docs/python.md): ``simulate`` and ``modes`` (``driveby simulate`` /
``driveby modes``), ``mfcc`` and ``di`` (``driveby mfcc`` / ``driveby di``),
``run_study`` (``driveby study``) and ``analyze`` (``driveby analyze``);
``load_study`` reads a study's output directory into pandas,
``load_features`` samples.h5's per-crossing MFCC into xarray.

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
from ._arrays import finite_1d

from . import stats  # noqa: E402  (driveby.stats: the statistics on your own arrays)

InputError.__module__ = __name__  # shown as driveby.InputError


def __getattr__(name):
    # driveby.plot needs matplotlib: imported when first used.
    if name == "plot":
        import importlib

        return importlib.import_module(".plot", __name__)
    raise AttributeError(f"module 'driveby' has no attribute {name!r}")

__all__ = [
    "InputError",
    "Simulation",
    "simulate",
    "modes",
    "mfcc",
    "di",
    "run_study",
    "load_study",
    "load_features",
    "analyze",
    "stats",
    "plot",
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
    return finite_1d(func, name, value, shape_text="a 1-D array of samples", finite_text="a signal must be finite",
                     unit="samples")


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

def _tqdm_progress():
    """A progress callable drawing a tqdm bar (Debian python3-tqdm; in a
    notebook the widget bar when ipywidgets is there, else the text one)."""
    try:
        from tqdm.auto import tqdm
    except ImportError as e:  # pragma: no cover
        raise ImportError("run_study(progress='tqdm') needs tqdm (Debian: apt-get install python3-tqdm)") from e
    state = {}

    def update(p):
        bar = state.get("bar")
        if bar is None:
            bar = state["bar"] = tqdm(total=p["total"], initial=p["done"], unit="sample", desc="study")
        bar.n = p["done"]
        if p["crossings_per_second"] is not None:
            bar.set_postfix_str(f"{p['crossings_per_second']:.1f} crossings/s", refresh=False)
        bar.refresh()
        if p["final"]:
            bar.close()

    return update


def run_study(config, out, *, threads: int = 0, lanes: int = 0, device: Optional[str] = None,
              format: Optional[str] = None, resume: bool = False,
              progress: Any = None, interval: float = 0.5, quiet: bool = True) -> dict:
    """Runs (or resumes) a Monte Carlo study into ``out`` (``driveby study``).

    ``config`` is a study file (path) or a dict with the TOML file's
    structure, read by the same strict reader (messages name ``<dict>``).
    ``threads``, ``lanes``, ``device`` (``"cpu"``, ``"cuda"``) and
    ``format`` (``"csv"``, ``"hdf5"``) are the command's flags; None keeps
    the study's own ``[study] device`` / ``[output] format``.

    ``progress``: a callable, or ``"tqdm"`` for a progress bar. It is called
    on the calling thread once the study has started, then every
    ``interval`` seconds (default 0.5), and once at the end (``final`` is
    True), with a dict: ``done`` and ``total`` (samples, counting those of an
    earlier run), ``done_this_run``, ``crossings`` (this run), ``elapsed``
    (s), ``crossings_per_second`` and ``eta`` (s; None until the first
    samples are written), ``final``. An exception it raises ends the calls
    and is raised when the study has stopped.

    The computation runs without the GIL. Ctrl-C (SIGINT, a notebook's
    "interrupt") or SIGTERM stops the study as it stops the command: the
    samples in flight are finished and written, and KeyboardInterrupt is
    raised with the way to resume (``resume=True``). Returns the run's
    summary (samples committed, crossings, wall time, failures).
    """
    if isinstance(config, dict):
        cfg: Any = config
        shown = "<dict>"
    else:
        cfg = _path("run_study", "config", config)
        shown = repr(cfg)
    out = _path("run_study", "out", out)
    threads = _count("run_study", "threads", threads)
    lanes = _count("run_study", "lanes", lanes)
    if threads > 1024:
        raise ValueError(f"run_study(): threads={threads}: must be in [0, 1024] (0: every core)")
    if lanes > 64:
        raise ValueError(f"run_study(): lanes={lanes}: must be in [0, 64] (0: the study's or the SIMD width)")
    if device is not None and device not in ("cpu", "cuda"):
        raise ValueError(f"run_study(): device={device!r}: expected 'cpu', 'cuda' or None (the study's [study] device)")
    if format is not None and format not in ("csv", "hdf5"):
        raise ValueError(f"run_study(): format={format!r}: expected 'csv', 'hdf5' or None (the study's [output] format)")
    if not isinstance(resume, bool):
        raise TypeError(f"run_study(): resume must be True or False (got {type(resume).__name__})")
    if isinstance(progress, str):
        if progress != "tqdm":
            raise ValueError(f"run_study(): progress={progress!r}: expected a callable, 'tqdm' or None")
        progress = _tqdm_progress()
    if progress is not None and not callable(progress):
        raise TypeError(f"run_study(): progress must be callable or 'tqdm' (got {type(progress).__name__})")
    interval = _real("run_study", "interval", interval)
    if not (0.01 <= interval <= 60):
        raise ValueError(f"run_study(): interval={interval}: must be in [0.01, 60] s")
    r = _driveby.run_study(cfg, out, threads, lanes, resume, bool(quiet), progress, device or "", format or "",
                           interval)
    if not r["complete"]:
        again = f"driveby.run_study({shown if shown != '<dict>' else 'config'}, {out!r}, resume=True)"
        raise KeyboardInterrupt(
            f"study interrupted after {r['next']} of {r['total']} samples, all written in order to {out}; "
            f"continue with {again}")
    return r


def _samples_frame(d: str, source: str):
    """The samples of study folder ``d`` as read by analyze's reader (one
    schema for CSV and HDF5), and what that reader left out."""
    import pandas as pd

    r = _driveby.load_samples(d, source)
    cols = {}
    for name in r["columns"]:
        v = r["data"][name]
        if name in r["missing"]:
            # Ids that do not apply: pandas' missing value, whatever sentinel
            # (an empty CSV cell, samples.h5's _FillValue) the file holds.
            cols[name] = pd.arrays.IntegerArray(np.asarray(v, dtype=np.uint64), np.asarray(r["missing"][name]))
        elif isinstance(v, list):
            cols[name] = np.array(v, dtype=object)
        elif v.dtype == np.uint64:  # counts and ids, all below 2^63 (docs/limits.md)
            cols[name] = v.astype(np.int64)
        else:
            cols[name] = v
    return pd.DataFrame(cols, columns=list(r["columns"])), list(r["warnings"])


def load_study(dir, *, scenarios: bool = True, source: str = "auto"):
    """A study's samples as a pandas DataFrame, one row per sample and frame
    (samples.csv's rows and columns, docs/studies.md).

    The rows are read by the reader ``driveby analyze`` uses, with its
    checks: a malformed or foreign file raises InputError naming the line
    (row); what it leaves out - a cut last row, the incomplete last sample
    of an interrupted study, samples.h5 rows past ``rows_committed`` - is
    said in a RuntimeWarning and in ``frame.attrs["warnings"]``.

    One schema for both formats: ``source`` ``"auto"`` (the samples file
    study.json's ``samples_file`` names; for a study.json without it,
    samples.h5 when the folder has one, else samples.csv), ``"csv"`` or
    ``"h5"`` give the same
    DataFrame, values and dtypes: counts and ids int64, ``frame`` int64,
    ``ok`` bool, reals float64, text object; the ids that may not apply
    (``profile_*``, ``ref_profile_*``, ``damage_count``) are pandas nullable
    ``UInt64`` with missing values (``pd.NA``) where the file has an empty
    cell (CSV) or the fill value 2^64 - 2 (HDF5).

    With ``scenarios`` (default) the scenario's columns of scenarios.csv are
    joined on ``scenario`` (as ``scenario_speed_kmh``, ``scenario_damage``,
    ...); ``frame.attrs`` holds ``study`` (study.json), ``scenarios``
    (scenarios.csv as a DataFrame) and ``warnings``.
    """
    import pandas as pd

    d = _path("load_study", "dir", dir)
    if source not in ("auto", "csv", "h5"):
        raise ValueError(f"load_study(): source={source!r}: expected 'auto', 'csv' or 'h5'")
    wanted = {"csv": "samples.csv", "h5": "samples.h5"}.get(source)
    if wanted and os.path.isdir(d) and not os.path.exists(os.path.join(d, wanted)):
        raise InputError(f"{os.path.join(d, wanted)}: no such file")
    samples, dropped = _samples_frame(d, source)
    for w in dropped:
        _warnings.warn(f"load_study(): {w}", RuntimeWarning, stacklevel=2)
    with open(os.path.join(d, "study.json")) as f:
        meta = json.load(f)
    scen = pd.read_csv(os.path.join(d, "scenarios.csv"), float_precision="round_trip")
    frame = samples
    if scenarios:
        renamed = scen.rename(columns={c: "scenario_" + c for c in scen.columns if c != "scenario"})
        frame = samples.merge(renamed, on="scenario", how="left", sort=False)
    frame.attrs["study"] = meta
    frame.attrs["scenarios"] = scen
    frame.attrs["warnings"] = dropped
    return frame


def load_features(dir, variant: Optional[str] = None):
    """The MFCC of every test crossing of a study written with ``[output]
    features = true`` (samples.h5's /features, docs/studies.md), as an
    ``xarray.DataArray`` mfcc[crossing, frame, coefficient].

    ``variant`` names a ``[[features]]`` variant (default: the first, the
    dataset ``/features/mfcc``; another ``<name>`` reads
    ``/features/mfcc_<name>`` and ``window_<name>``). Along ``crossing``
    the coordinates say which crossing each row is - ``scenario``,
    ``sample`` (the sample within its scenario, as in samples.csv) and
    ``index`` (the test crossing k of crossings.csv, role ``test``), and
    ``global_sample`` - and its conditions: ``speed_kmh``, ``payload``,
    ``ei_factor``, ``damage`` (the case's name), ``damage_severity``,
    ``damage_position`` and ``window`` (samples per frame; 0 for a crossing
    that failed, whose coefficients are NaN); ``position`` (m) is the
    frame's. Only the samples committed to the file are read
    (``samples_committed``); the file must be this study's (its
    ``study_hash`` is study.json's). Needs h5py and xarray (Debian
    python3-h5py, python3-xarray).
    """
    d = _path("load_features", "dir", dir)
    try:
        import h5py
        import xarray as xr
    except ImportError as e:
        raise ImportError(f"load_features() needs h5py and xarray (Debian: python3-h5py python3-xarray): {e}") from e
    meta_path = os.path.join(d, "study.json")
    if not os.path.exists(meta_path):
        raise InputError(f"{meta_path}: no such file (not a study directory)")
    with open(meta_path) as f:
        meta = json.load(f)
    # study.json names its samples file (samples_file; absent before it did: samples.h5).
    recorded = meta.get("samples_file") if isinstance(meta.get("samples_file"), dict) else {}
    path = os.path.join(d, recorded.get("name", "samples.h5"))
    if recorded.get("format", "hdf5") != "hdf5":
        raise InputError(f"{meta_path}: the study wrote {recorded.get('name')} (features are written to samples.h5 "
                         "only: [output] format = \"hdf5\", features = true)")
    names = list(meta.get("feature_variants") or ["default"])
    if variant is None:
        variant = names[0]
    variant = _text("load_features", "variant", variant)
    if variant not in names:
        raise ValueError(f"load_features(): variant={variant!r}: the study's feature variants are {names}")
    suffix = "" if variant == names[0] else "_" + variant
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file (features are written to samples.h5 only: [output] format = "
                         "\"hdf5\", features = true)")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"{path}: cannot be read as HDF5 ({e})") from e
    with f:
        stored = f.attrs.get("study_hash")
        stored = stored.decode() if isinstance(stored, bytes) else stored
        if stored != meta.get("study_hash"):
            raise InputError(f"{path}: study_hash {stored} is not study.json's ({meta.get('study_hash')})")
        if "features" not in f:
            raise InputError(f"{path}: no /features (the study was run without [output] features = true)")
        g = f["features"]
        per_sample = max(int(n) for n in meta["assessment"]["crossings"]) if "assessment" in meta else 1
        n = int(f.attrs["samples_committed"]) * per_sample
        mfcc = g["mfcc" + suffix][:n]
        gs = g["sample"][:n].astype(np.int64)
        samples = int(meta["samples_per_scenario"])
        coords = {
            "global_sample": ("crossing", gs),
            "scenario": ("crossing", gs // samples),
            "sample": ("crossing", gs % samples),
            "index": ("crossing", g["crossing"][:n].astype(np.int64)),
            "window": ("crossing", g["window" + suffix][:n].astype(np.int64)),
        }
        # Conditions per crossing: in files written since they were added.
        for c in ("speed_kmh", "payload", "ei_factor", "damage_severity", "damage_position"):
            if c in g:
                coords[c] = ("crossing", g[c][:n])
        if "damage" in g:
            coords["damage"] = ("crossing", g["damage"].asstr()[:n].astype(object))
        if "position" in f:
            coords["position"] = ("frame", f["position"][:])
        return xr.DataArray(mfcc, dims=("crossing", "frame", "coefficient"), coords=coords, name="mfcc" + suffix,
                            attrs={"feature": variant, "study_hash": stored})


def analyze(dir, *, far=0.01, summary="max", score="di", tolerance=None, confidence=0.95, bootstrap=2000,
            pod=0.9, pod_link="logit", out=None, figures=None) -> dict:
    """Detection statistics of a study (``driveby analyze``), computed by the
    same code: a dict of DataFrames named like the files the command writes
    (``"roc"`` for roc.csv, ``"auc"``, ``"thresholds"``, ``"pod"``, ...),
    plus ``"report"`` (report.json as a dict; figures "skipped"),
    ``"summary"`` (the printed text) and ``"out"`` (the folder written).
    The tables and report.json are written where the command writes them:
    ``out``, or by default ``DIR/analysis/<summary>-<score>/`` (e.g.
    ``DIR/analysis/max-di``), under the same lock; with ``figures``
    (``"png"``, ``"svg"`` or ``"pdf"``) the command's figures too, drawn by
    driveby.plot.analysis_figures into ``<out>/figures`` (``result["figures"]``
    lists them).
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
        "pod_link": _text("analyze", "pod_link", pod_link),
    }
    if tolerance is not None:
        o["tolerance"] = _real("analyze", "tolerance", tolerance)
    if out is not None:
        o["out"] = _path("analyze", "out", out)
    if figures is not None:
        if figures not in ("png", "svg", "pdf"):
            raise ValueError(f"analyze(): figures={figures!r}: expected 'png', 'svg', 'pdf' or None")
    files, report, text, written = _driveby.analyze(o)
    result: Dict[str, Any] = {}
    for name, data in files:
        key = name[:-4] if name.endswith(".csv") else name
        result[key] = pd.read_csv(io.BytesIO(data), float_precision="round_trip") if data.strip() else pd.DataFrame()
    result["report"] = report
    result["summary"] = text
    result["out"] = written
    if figures is not None:
        from . import plot

        result["figures"] = plot.analysis_figures(written, format=figures)
    return result
