"""susp_ros: connected hydropneumatic half-vehicle suspension, FL+LQR control, ROS 2 nodes.

The compiled kernels are cached on disk by numba. Numba invalidates a cached function
when its own source file changes, but not when a function it calls (in another file)
changes, so an edit of ``plant.py`` could silently keep running the old closed loop of
``fastloop.py``. The cache therefore lives in a folder named after a hash of every
compiled source file and of every file whose constants they freeze (the slot names of
``layout.py``, the hybrid laws' terms of ``params.py``): any edit starts a fresh cache.
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_COMPILED_SOURCES = (
    "model/hydraulics.py",
    "model/layout.py",
    "model/params.py",  # HYBRID_TERMS: the order of the hybrid laws' slots in control/kernels.py
    "model/plant.py",
    "engine/period.py",
    "engine/stepper.py",
    "engine/fastloop.py",
    "control/kernels.py",
    "control/preview.py",
    "control/preview_hybrid.py",
)


def _numba_cache_dir() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for rel in _COMPILED_SOURCES:
        path = here / rel
        digest.update(path.read_bytes() if path.is_file() else rel.encode())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "susp_ros" / "numba"
    return str(base / digest.hexdigest()[:16])


os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
