"""PEP 517 build backend of driveby (pyproject.toml): drives the project's
CMake build and packs python/driveby plus the compiled extension into a
wheel.

Standard library only, so it runs offline (`pip install --no-build-isolation
.` with Debian's pip) exactly as in an isolated build environment. The CMake
build is the one the command line uses (same flags, so the module's results
are the command's bytes); only the target ``driveby_python`` is built.

Settings (pyproject.toml [tool.driveby], overridden by pip's
``--config-settings KEY=VALUE``, overridden by the environment):

- ``build-dir`` (``DRIVEBY_BUILD_DIR``): the CMake build folder, relative to
  the source; a folder already configured (CMakeCache.txt) is reused as it
  is, e.g. ``build`` after scripts/build.sh, so nothing is compiled twice;
- ``cmake-args`` (``DRIVEBY_CMAKE_ARGS``): extra configure arguments for a
  new folder.
"""

from __future__ import annotations

import base64
import hashlib
import os
import re
import shlex
import subprocess
import sys
import sysconfig
import zipfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
NAME = "driveby"


def _fail(msg: str):
    sys.stderr.write("driveby build backend: " + msg + "\n")
    raise SystemExit(1)


def _pyproject() -> dict:
    path = os.path.join(ROOT, "pyproject.toml")
    try:
        import tomllib  # Python 3.11
    except ImportError:  # pragma: no cover
        try:
            import tomli as tomllib
        except ImportError:
            _fail("reading pyproject.toml needs Python 3.11 (tomllib) or the package tomli")
    with open(path, "rb") as f:
        return tomllib.load(f)


def _version() -> str:
    with open(os.path.join(ROOT, "CMakeLists.txt")) as f:
        m = re.search(r"project\(\s*driveby\s+VERSION\s+([0-9][0-9.]*)", f.read())
    if not m:
        _fail("CMakeLists.txt: no project(driveby VERSION x.y.z)")
    return m.group(1)


def _setting(config_settings, key: str, env: str, default):
    if env in os.environ and os.environ[env]:
        return os.environ[env]
    if config_settings and config_settings.get(key):
        return config_settings[key]
    return _pyproject().get("tool", {}).get("driveby", {}).get(key, default)


def _metadata() -> str:
    p = _pyproject()["project"]
    lines = ["Metadata-Version: 2.1", f"Name: {NAME}", f"Version: {_version()}", f"Summary: {p['description']}",
             f"Requires-Python: {p['requires-python']}", f"License: {p['license']['text']}"]
    lines += [f"Requires-Dist: {d}" for d in p.get("dependencies", [])]
    for extra, deps in p.get("optional-dependencies", {}).items():
        lines.append(f"Provides-Extra: {extra}")
        lines += [f'Requires-Dist: {d}; extra == "{extra}"' for d in deps]
    lines.append("Description-Content-Type: text/markdown")
    with open(os.path.join(ROOT, p["readme"])) as f:
        readme = f.read()
    return "\n".join(lines) + "\n\n" + readme


def _tag() -> str:
    impl = f"cp{sys.version_info.major}{sys.version_info.minor}"
    plat = sysconfig.get_platform().replace("-", "_").replace(".", "_")
    return f"{impl}-{impl}-{plat}"


def _run(cmd):
    sys.stderr.write("driveby build backend: " + " ".join(shlex.quote(c) for c in cmd) + "\n")
    r = subprocess.run(cmd, cwd=ROOT)
    if r.returncode != 0:
        _fail(f"{cmd[0]} failed (exit code {r.returncode})")


def _cache_value(build: str, key: str):
    try:
        with open(os.path.join(build, "CMakeCache.txt")) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return line.split("=", 1)[1].strip()
    except OSError:
        return None
    return None


def _build(config_settings) -> str:
    build = os.path.join(ROOT, _setting(config_settings, "build-dir", "DRIVEBY_BUILD_DIR", "build-python"))
    if not os.path.exists(os.path.join(build, "CMakeCache.txt")):
        args = shlex.split(_setting(config_settings, "cmake-args", "DRIVEBY_CMAKE_ARGS", ""))
        _run(["cmake", "-S", ROOT, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DDRIVEBY_PYTHON=ON",
              "-DDRIVEBY_BUILD_TESTS=OFF", "-DDRIVEBY_BUILD_BENCHMARKS=OFF",
              f"-DPython_EXECUTABLE={sys.executable}"] + args)
    else:
        # A tree built for another interpreter would give an extension this
        # one cannot load: say so instead of packing it.
        want = f"{sys.version_info.major}.{sys.version_info.minor}"
        exe = _cache_value(build, "Python_EXECUTABLE")
        if exe:
            got = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                                 capture_output=True, text=True).stdout.strip()
            if got and got != want:
                _fail(f"{build} was configured for {exe} (Python {got}); this pip runs Python {want}: "
                      f"choose another build-dir or configure with -DPython_EXECUTABLE={sys.executable}")
    jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL") or str(min(os.cpu_count() or 1, 2))
    _run(["cmake", "--build", build, "--target", "driveby_python", "-j", jobs])
    pkg = os.path.join(build, "python", NAME)
    if not any(f.startswith("_driveby") and f.endswith(sysconfig.get_config_var("EXT_SUFFIX") or ".so")
               for f in os.listdir(pkg)):
        _fail(f"{pkg}: the build made no extension for this interpreter "
              f"({sysconfig.get_config_var('EXT_SUFFIX')}); is the Python module on (DRIVEBY_PYTHON)?")
    return pkg


def _record_line(arc: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{arc},sha256={digest},{len(data)}"


def _dist_info_files() -> dict:
    wheel = f"Wheel-Version: 1.0\nGenerator: driveby_backend\nRoot-Is-Purelib: false\nTag: {_tag()}\n"
    return {"METADATA": _metadata().encode(), "WHEEL": wheel.encode(), "top_level.txt": b"driveby\n"}


# ---------------------------------------------------------------- PEP 517 hooks

def get_requires_for_build_wheel(config_settings=None):
    return []


def get_requires_for_build_sdist(config_settings=None):
    return []


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    info = f"{NAME}-{_version()}.dist-info"
    os.makedirs(os.path.join(metadata_directory, info), exist_ok=True)
    for name, data in _dist_info_files().items():
        with open(os.path.join(metadata_directory, info, name), "wb") as f:
            f.write(data)
    return info


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    pkg = _build(config_settings)
    version = _version()
    info = f"{NAME}-{version}.dist-info"
    name = f"{NAME}-{version}-{_tag()}.whl"
    records = []
    ext = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    with zipfile.ZipFile(os.path.join(wheel_directory, name), "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(os.listdir(pkg)):
            if f.endswith(".py") or (f.startswith("_driveby") and f.endswith(ext)):
                with open(os.path.join(pkg, f), "rb") as fh:
                    data = fh.read()
                z.writestr(f"{NAME}/{f}", data)
                records.append(_record_line(f"{NAME}/{f}", data))
        for f, data in _dist_info_files().items():
            z.writestr(f"{info}/{f}", data)
            records.append(_record_line(f"{info}/{f}", data))
        records.append(f"{info}/RECORD,,")
        z.writestr(f"{info}/RECORD", "\n".join(records) + "\n")
    return name


def build_sdist(sdist_directory, config_settings=None):
    """The files git tracks (a source archive that builds like the checkout)."""
    import tarfile

    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True).stdout.split(b"\0")
    files = [f.decode() for f in files if f]
    if not files:
        _fail("an sdist is made from a git checkout (git ls-files found nothing)")
    base = f"{NAME}-{_version()}"
    name = base + ".tar.gz"
    with tarfile.open(os.path.join(sdist_directory, name), "w:gz") as t:
        for f in files:
            if os.path.exists(os.path.join(ROOT, f)):
                t.add(os.path.join(ROOT, f), arcname=f"{base}/{f}", recursive=False)
        info = tarfile.TarInfo(f"{base}/PKG-INFO")
        data = _metadata().encode()
        info.size = len(data)
        import io

        t.addfile(info, io.BytesIO(data))
    return name
