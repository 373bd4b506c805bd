"""Which implementation of the tracker's hot path runs: compiled (numba) kernels or the numpy reference.

The tracker's per-camera work per iteration is a few thousand contour samples: sampling the hull
edges of the silhouette and testing their visibility, sampling the colour evidence along each
normal and splitting it (the force), and back-projecting the shifted points to Plücker lines; then
the solver assembles the normal equations of all of them. In numpy that is many small array
operations, each with its own Python overhead and temporary arrays; :mod:`.numba_impl` does the same
arithmetic in one compiled loop per job. The numpy code (``region.silhouette``, ``region.forces``,
``Camera.plucker_lines``, ``solver.Problem.normal_equations``) stays the reference; every kernel
takes the same inputs and returns the same outputs as the numpy code it replaces, and
``test/region/test_kernels.py`` and ``test/solver/test_kernels.py`` keep both equal to a stated
tolerance.

``TrackerConfig.kernels`` selects: ``'numba'`` (error if numba cannot be imported), ``'numpy'``,
or ``'auto'`` (numba when it imports, else numpy). Compiled code is cached on disk
(``cache=True``, explicit signatures, so importing :mod:`.numba_impl` compiles or loads everything
at once and no call can trigger a compile mid-frame); only the first import on a machine
compiles (~10-30 s); the cache goes next to
the module when that directory is writable (a source checkout, a venv), otherwise to
``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/constrained_mocap_ros/numba`` (default
``~/.cache/...``), else a directory in the system temp dir (a read-only colcon install, CI).
"""
from __future__ import annotations

import os
import tempfile
from functools import lru_cache
from pathlib import Path
from types import ModuleType

from .errors import KernelError

__all__ = ['KERNELS', 'KernelError', 'compiled', 'loaded_kernels', 'numba_kernels', 'resolve_kernels', 'set_cache_dir']

#: The values of ``TrackerConfig.kernels``.
KERNELS = ('auto', 'numba', 'numpy')


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def set_cache_dir(module_dir: Path | None = None) -> str | None:
    """Point numba's on-disk cache at a writable directory (call before numba is imported).

    Args:
        module_dir: where the kernels' source is (default: this package's directory).

    Returns:
        The cache directory set in ``NUMBA_CACHE_DIR``; None when the variable was already set or
        numba's default (``__pycache__`` next to the source) is writable.
    """
    if os.environ.get('NUMBA_CACHE_DIR'):
        return None
    module_dir = Path(__file__).resolve().parent if module_dir is None else module_dir
    if os.access(module_dir, os.W_OK | os.X_OK) and _writable(module_dir / '__pycache__'):
        return None
    xdg = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    for candidate in (Path(xdg) / 'constrained_mocap_ros' / 'numba',
                      Path(tempfile.gettempdir()) / f'constrained_mocap_ros-numba-{os.getuid()}'):
        if _writable(candidate):
            os.environ['NUMBA_CACHE_DIR'] = str(candidate)
            return str(candidate)
    return None


@lru_cache(maxsize=1)
def _load() -> ModuleType | None:
    """The compiled kernels module, or None when numba cannot be imported."""
    set_cache_dir()
    try:
        from . import numba_impl
    except ImportError:
        return None
    return numba_impl


def resolve_kernels(name: str) -> str:
    """``'numba'`` or ``'numpy'``: what ``kernels = name`` runs on this machine.

    Raises:
        KernelError: ``name`` is not one of :data:`KERNELS`, or is ``'numba'`` and numba cannot be imported.
    """
    if name not in KERNELS:
        msg = f'kernels = {name!r}, expected one of {list(KERNELS)}'
        raise KernelError(msg)
    if name == 'numpy':
        return 'numpy'
    if _load() is None:
        if name == 'numba':
            msg = 'kernels = numba, but numba cannot be imported (pip install numba, or kernels: auto)'
            raise KernelError(msg)
        return 'numpy'
    return 'numba'


def compiled(name: str) -> bool:
    """True when ``kernels = name`` runs the compiled kernels."""
    return resolve_kernels(name) == 'numba'


def numba_kernels() -> ModuleType:
    """The compiled kernels module (call only after :func:`compiled` returned True)."""
    mod = _load()
    if mod is None:
        msg = 'numba kernels requested but numba cannot be imported'
        raise KernelError(msg)
    return mod


def loaded_kernels() -> ModuleType | None:
    """The compiled kernels module if this process has loaded it already (a :func:`compiled` call
    that resolved to numba, e.g. a tracker's camera group), else None; never loads it.

    For code below the kernel selection whose compiled form is bit-equal to its numpy form (the
    forward kinematics): it uses the kernels where they are loaded anyway, and a short command
    that never asked for them does not pay numba's import (~3 s with a warm cache).
    """
    if _load.cache_info().currsize == 0:
        return None
    return _load()
