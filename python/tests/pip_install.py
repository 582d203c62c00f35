"""ctest Python.pip_install: `pip install --no-build-isolation .` into a fresh
venv of Debian's python3 (--system-site-packages: numpy, pandas, pytest
from Debian), import from that venv alone, the pytest suite run by the
venv's interpreter, `pip wheel .`, then `pip uninstall driveby`.

    python3 pip_install.py SOURCE_DIR BUILD_DIR [pytest args...]

The backend reuses BUILD_DIR (DRIVEBY_BUILD_DIR), already built by the
time ctest runs, so nothing is compiled twice. Offline: --no-index.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile


def run(cmd, env, cwd=None, check=True):
    print("+ " + " ".join(cmd), flush=True)
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    sys.stdout.write(r.stdout[-1500:])
    sys.stderr.write(r.stderr[-4000:])
    if check and r.returncode != 0:
        sys.exit("FAILED (exit code %d): %s" % (r.returncode, " ".join(cmd)))
    return r


def main():
    source, build = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    pytest_args = sys.argv[3:]
    try:
        import venv  # noqa: F401
        import ensurepip  # noqa: F401
    except ImportError:
        print("skipped: no venv/ensurepip (Debian: apt-get install python3-venv)")
        return 77
    tmp = tempfile.mkdtemp(prefix="driveby_pip_")
    try:
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
        env["DRIVEBY_BUILD_DIR"] = build
        env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
        venv_dir = os.path.join(tmp, "venv")
        run([sys.executable, "-m", "venv", "--system-site-packages", venv_dir], env)
        py = os.path.join(venv_dir, "bin", "python")
        run([py, "-m", "pip", "install", "--no-build-isolation", "--no-index", source], env)

        # The venv, not the build tree, provides the package, with its metadata.
        r = run([py, "-c", "import driveby, driveby.stats, driveby.plot, sys; print(driveby.__file__); "
                           "print(driveby.__version__); print(driveby._driveby.__file__)"], env, cwd=tmp)
        where, version, ext = r.stdout.split()
        assert where.startswith(venv_dir), where
        assert ext.startswith(venv_dir), ext
        with open(os.path.join(source, "CMakeLists.txt")) as f:
            want = re.search(r"project\(driveby VERSION ([0-9.]+)", f.read()).group(1)
        assert version == want, (version, want)
        show = run([py, "-m", "pip", "show", "driveby"], env).stdout
        assert re.search(r"^Version: %s$" % re.escape(want), show, re.M), show
        assert "Requires: numpy, pandas" in show, show
        listed = run([py, "-m", "pip", "list"], env).stdout
        assert re.search(r"^driveby\s+%s" % re.escape(want), listed, re.M), listed

        # The suite, run by the venv's interpreter on the installed package.
        env_tests = dict(env)
        env_tests["DRIVEBY_BINARY"] = os.path.join(build, "bin", "driveby")
        env_tests["DRIVEBY_SOURCE_DIR"] = source
        r = run([py, "-m", "pytest", "-q", "-p", "no:cacheprovider", os.path.join(source, "python", "tests")]
                + pytest_args, env_tests, cwd=tmp, check=False)
        if r.returncode != 0:
            sys.exit("FAILED: the pytest suite in the venv (exit code %d)" % r.returncode)

        # pip wheel: one wheel holding the extension and the metadata.
        wheels = os.path.join(tmp, "wheels")
        run([py, "-m", "pip", "wheel", "--no-build-isolation", "--no-index", "--no-deps", "-w", wheels, source], env)
        (whl,) = [f for f in os.listdir(wheels) if f.endswith(".whl")]
        assert whl.startswith("driveby-%s-cp3" % want), whl
        names = zipfile.ZipFile(os.path.join(wheels, whl)).namelist()
        assert any(re.match(r"driveby/_driveby\..*\.so$", n) for n in names), names
        for n in ("driveby/__init__.py", "driveby/stats.py", "driveby/plot.py",
                  "driveby-%s.dist-info/METADATA" % want, "driveby-%s.dist-info/RECORD" % want):
            assert n in names, (n, names)

        # pip uninstall removes it: the venv no longer imports driveby.
        run([py, "-m", "pip", "uninstall", "-y", "driveby"], env)
        r = run([py, "-c", "import driveby"], env, cwd=tmp, check=False)
        assert r.returncode != 0 and "No module named 'driveby'" in r.stderr, r.stderr
        print("pip install / import / pytest / wheel / uninstall: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
