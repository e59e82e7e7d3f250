"""pymgran: rods and granular jets penetrating a light granular bed (2D, SI units)."""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

__version__ = "0.1.0"

#: the modules whose numba kernels call one another
_NUMBA_SOURCES = (
    "physics/contact.py",
    "engines/neighbours.py",
    "engines/reference_kernel.py",
    "engines/reference_ledger.py",
    "engines/chipmunk_kernel.py",
    "engines/portable_math.py",
    "render/discs.py",
    "render/montage.py",
)


def _numba_cache_dir() -> str:
    """numba's on-disk cache, one folder per version of the kernels' sources: numba's own
    cache checks only a function's own file, so a kernel that calls an edited kernel of
    another module would load a stale build (seen: a changed Verlet-list rule ignored)."""
    h = _hashlib.sha256()
    here = _Path(__file__).resolve().parent
    for name in _NUMBA_SOURCES:
        h.update((here / name).read_bytes())
    base = _os.environ.get("PYMGRAN_CACHE") or str(_Path.home() / ".cache" / "pymgran")
    return str(_Path(base) / "numba" / h.hexdigest()[:16])


_os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
