"""Where numba keeps navopt's compiled kernels: a user cache folder, never the package's own.

By default numba writes its cache into `__pycache__` beside each source file. For an installed
navopt that is site-packages/navopt/__pycache__, which pip does not know of: uninstalling navopt
(as `pip install -e` does before an editable install) leaves that folder behind, and Python then
imports it as an empty namespace package in place of the new install. So the cache goes to
$NAVOPT_CACHE_DIR, else $XDG_CACHE_HOME/navopt/numba (~/.cache/navopt/numba), else a folder in
the temporary directory; a NUMBA_CACHE_DIR the user set is left as it is. numba keys each entry by
its source file's full path and stamp, so installs of different versions do not mix.

The folder is handed to numba through NUMBA_CACHE_DIR, which numba reads when it is imported and
worker processes inherit, and through numba.config (read when a kernel is decorated) for a numba
imported before navopt.

`start_numba` starts numba itself before a timed call, so that its one-off cost is nobody's time.
"""

from __future__ import annotations

import os
import sys
import tempfile
from functools import cache
from pathlib import Path


def cache_folder() -> Path:
    """The first of the candidate folders that can be created and written to."""
    candidates = []
    if os.environ.get("NAVOPT_CACHE_DIR"):
        candidates.append(Path(os.environ["NAVOPT_CACHE_DIR"]))
    xdg = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    candidates.append(Path(xdg) / "navopt" / "numba")
    candidates.append(Path(tempfile.gettempdir()) / f"navopt-numba-{os.getuid()}")
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(folder, os.W_OK | os.X_OK):
            return folder
    return candidates[-1]  # numba then falls back to its own choice, with a warning


def keep_out_of_the_package() -> None:
    """Point numba's cache at `cache_folder()` unless the user chose a folder already."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    folder = str(cache_folder())
    os.environ["NUMBA_CACHE_DIR"] = folder  # read when numba is imported
    config = sys.modules.get("numba.core.config")
    if config is not None:  # imported before navopt: it read its environment already
        config.CACHE_DIR = folder


@cache
def start_numba() -> None:
    """Start numba's compiler now: its first kernel in a process, however small, costs 0.3 s on
    a 2-core machine (its compiler and target set up once), which a timed call would otherwise
    count as its own (`navopt plan`'s planner, whose next kernels load in 0.01 s each)."""
    import numba

    numba.njit(cache=True)(_nothing)()


def _nothing() -> int:
    return 0
