"""ctest Python.notebook_quickstart: executes a notebook with Debian's
jupyter-nbconvert and python3-ipykernel (`jupyter nbconvert --execute`), in a
scratch folder; a failing cell fails the test. Exit 77 (skip) when
nbconvert or the kernel is missing.

    python3 run_notebook.py NOTEBOOK.ipynb
"""
import os
import shutil
import subprocess
import sys
import tempfile


def main():
    nb = os.path.abspath(sys.argv[1])
    jupyter = shutil.which("jupyter")
    if jupyter is None:
        print("skipped: no jupyter (Debian: apt-get install jupyter-nbconvert python3-ipykernel)")
        return 77
    try:
        import ipykernel  # noqa: F401
    except ImportError:
        print("skipped: no ipykernel (Debian: apt-get install python3-ipykernel)")
        return 77
    tmp = tempfile.mkdtemp(prefix="driveby_nb_")
    try:
        work = os.path.join(tmp, os.path.basename(nb))
        shutil.copy(nb, work)
        cmd = [jupyter, "nbconvert", "--to", "notebook", "--execute", "--ExecutePreprocessor.timeout=240",
               "--output", os.path.join(tmp, "executed.ipynb"), work]
        print("+ " + " ".join(cmd), flush=True)
        r = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        sys.stdout.write(r.stdout[-3000:])
        sys.stderr.write(r.stderr[-6000:])
        return 0 if r.returncode == 0 else 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
