"""ctest's entry to one pytest file: skips (exit 77, ctest's SKIP_RETURN_CODE)
with a message when this interpreter has no pytest."""
import sys

try:
    import pytest
except ImportError:
    print(f"{sys.executable} has no pytest (Debian: apt-get install python3-pytest): Python tests skipped")
    sys.exit(77)

sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", *sys.argv[1:]]))
