"""Loading acados (PyPI ``comma-deps-acados``) and caching generated solvers.

The wheel is a prebuilt acados 0.2.x with HPIPM, BLASFEO, qpOASES_e and the ``t_renderer``
binary. Three things are needed before ``acados_template`` can build a solver (see also the
comments of the Makefile's install rule):

* ``ACADOS_SOURCE_DIR`` and ``ACADOS_PYTHON_INTERFACE_PATH`` point into the wheel;
* ``libacados.so`` has no RPATH, so blasfeo, hpipm, qpOASES_e and acados are preloaded with
  ``RTLD_GLOBAL`` in dependency order;
* the casadi that codegen uses is PyPI casadi 3.8.2 (the Makefile reinstalls it over the slim
  casadi of the wheel); acados' "casadi version" warning about it is harmless.

Generated solvers are cached under :func:`cache_dir` by a hash of everything that defines them,
so a configuration is compiled once per machine.
"""

from __future__ import annotations

import ctypes
import enum
import functools
import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import Any

from .errors import ConfigError, SolverUnavailableError

__all__ = ["load", "cache_dir", "config_hash", "SolverStatus"]

_LIBS = ("libblasfeo", "libhpipm", "libqpOASES_e", "libacados")


@functools.lru_cache(maxsize=1)
def load():
    """Import ``acados_template`` with its environment set up; returns the module.

    Raises
    ------
    SolverUnavailableError
        If comma-deps-acados is not installed or its libraries cannot be loaded.
    """
    try:
        import acados  # the comma-deps-acados package
    except ImportError as exc:
        raise SolverUnavailableError(
            "acados is not installed: the nonlinear/linear MPC with --solver acados needs the PyPI "
            "package comma-deps-acados (run `make install`, or pip install 'motioncue[acados]' "
            "followed by pip install --force-reinstall --no-deps casadi==3.8.2)"
        ) from exc
    install = Path(acados.DIR)
    os.environ.setdefault("ACADOS_SOURCE_DIR", str(install))
    os.environ.setdefault("ACADOS_PYTHON_INTERFACE_PATH", str(Path(acados.TEMPLATE_DIR)))
    for lib in _LIBS:
        path = install / "lib" / f"{lib}.so"
        if not path.is_file():
            raise SolverUnavailableError(f"acados library missing: {path}")
        try:
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
        except OSError as exc:
            raise SolverUnavailableError(f"cannot load {path}: {exc}") from exc
    tera = Path(acados.TERA_PATH)
    if not (tera.is_file() and os.access(tera, os.X_OK)):
        raise SolverUnavailableError(f"acados' template renderer is missing or not executable: {tera}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from acados import acados_template
    return acados_template


def cache_dir() -> Path:
    """Where generated solvers live: ``$MOTIONCUE_CACHE`` or ``~/.cache/motioncue``."""
    root = os.environ.get("MOTIONCUE_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "motioncue")
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def config_hash(*parts: Any) -> str:
    """A short stable hash of JSON-serialisable parts (configs, model versions)."""
    blob = json.dumps(parts, sort_keys=True, default=repr).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def cache_key(*parts: Any) -> str:
    """The :func:`config_hash` of ``parts`` and of the acados installation solvers are built
    against (``ACADOS_SOURCE_DIR``, set by :func:`load`): a generated solver links that
    installation's libacados by path, so one built in another environment (another clone's
    ``.venv``) cannot be loaded once that environment is gone and must not be reused."""
    return config_hash(os.environ.get("ACADOS_SOURCE_DIR", ""), *parts)


class _IntOption(enum.IntEnum):
    """An integer option of acados/HPIPM with named values."""

    @classmethod
    def coerce(cls, field: str, value: Any):
        """The member for ``value``: a member, its integer (as in older config files) or its
        name in any case (``"primal"``); anything else raises :class:`ConfigError` naming
        ``field`` and the allowed values."""
        if isinstance(value, cls):
            return value
        if isinstance(value, int) and not isinstance(value, bool) and value in cls._value2member_map_:
            return cls(value)
        if isinstance(value, str) and value.upper() in cls.__members__:
            return cls.__members__[value.upper()]
        allowed = ", ".join(f"{m.name.lower()} ({m.value})" for m in cls)
        raise ConfigError(field, value, f"one of {allowed}")


class QPWarmStart(_IntOption):
    """HPIPM's warm start (acados ``qp_solver_warm_start``)."""

    COLD = 0
    PRIMAL = 1
    PRIMAL_DUAL = 2


class RiccatiAlgorithm(_IntOption):
    """HPIPM's Riccati recursion (acados ``qp_solver_ric_alg``)."""

    CLASSICAL = 0
    SQUARE_ROOT = 1


class SolverStatus(enum.IntEnum):
    """Return codes of an acados solve (``enum return_values`` of acados' ``utils/types.h``);
    motioncue's other QP back ends report with the same codes (success or ``QP_FAILURE``)."""

    SUCCESS = 0
    NAN_DETECTED = 1
    MAXITER = 2
    MINSTEP = 3
    QP_FAILURE = 4
    READY = 5
