"""Test session settings: a private cache of compiled code, and no GUI for Matplotlib."""

import os
import tempfile

collect_ignore = ["src/rabc/__main__.py"]

# Compiled libraries go to a folder of this session (removed at exit), so that tests neither
# depend on nor fill the user's cache. Compilation itself stays on: it is the default path.
_CACHE = tempfile.TemporaryDirectory(prefix="rabc-test-cache-")
os.environ["RABC_CACHE_DIR"] = _CACHE.name
os.environ.setdefault("MPLBACKEND", "Agg")
