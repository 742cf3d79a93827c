"""Recordings: scenarios stored as CSV or Parquet files.

File layout
-----------
One row per sample, one column per channel, units in the column names. The format follows
the file extension: ``.csv`` (comma-separated, header row, ``.`` as decimal point) or
``.parquet`` / ``.pq``.

=================  ========  ===================================================================
column             required  meaning
=================  ========  ===================================================================
``time_s``         yes       sample time [s], strictly increasing and uniform
``f_x_mps2``       yes       specific force at the eye point, vehicle x (forward) [m/s^2]
``f_y_mps2``       yes       specific force, vehicle y (right) [m/s^2]
``f_z_mps2``       yes       specific force, vehicle z (down) [m/s^2]; -9.81 upright at rest
``omega_x_radps``  yes       angular velocity at the eye point, vehicle x (roll rate) [rad/s]
``omega_y_radps``  yes       angular velocity, vehicle y (pitch rate) [rad/s]
``omega_z_radps``  yes       angular velocity, vehicle z (yaw rate, > 0 turning right) [rad/s]
``roll_rad``       no        vehicle roll (Z-Y-X angles) [rad]
``pitch_rad``      no        vehicle pitch [rad]
``yaw_rad``        no        vehicle yaw, continuous (not wrapped) [rad]
``speed_mps``      no        vehicle speed [m/s]
``x_m``, ``y_m``   no        CoG position on the ground, x north and y east [m]
=================  ========  ===================================================================

The three attitude columns and the two position columns go together: give all or none.
Specific force is ``f = a - g`` with z down (the convention of ``docs/frames.md``): a
recording from an accelerometer that reads +9.81 m/s^2 upward at rest must flip its z axis.

Checks when reading (each raises :class:`~motioncue.errors.InputDataError` naming the column
and the first bad row; rows count from 0 at the first data row under the header):

* a required column is missing, or a column has a value that is not a number, NaN or inf;
* ``time_s`` does not increase strictly;
* ``time_s`` is not uniform: a step differs from the median step by more than 1 % (pass
  ``dt=`` to :func:`read_recording`, or ``--resample`` to the ``motioncue`` command, to
  resample onto a uniform grid explicitly, by linear interpolation; nothing is resampled
  silently);
* the file is semicolon-separated (one header cell holding ``;``): the layout is comma-separated;
* the z axis points up: the mean of ``f_z_mps2`` is above ``+g / 2`` (a car reads about
  ``-9.81`` m/s^2 with z down; :data:`Z_UP_LIMIT`);
* an absurd magnitude: a specific-force component beyond 50 m/s^2 or an angular-velocity
  component beyond 10 rad/s (both far beyond any car; usually a unit mistake, e.g. g or deg/s);
* fewer than 10 rows.

Columns not in the table are ignored with a :class:`UserWarning` that lists them. Writing
uses 17 significant digits in CSV, so a write / read round trip returns the same numbers
(to 1e-12 and better); Parquet also stores the scenario's name, description and parameters
in its schema metadata.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from ..errors import ConfigError, InputDataError
from .scenario import MAX_ANGULAR_VELOCITY, MAX_SPECIFIC_FORCE, Scenario

__all__ = ["REQUIRED_COLUMNS", "OPTIONAL_COLUMNS", "write_recording", "read_recording",
           "MIN_ROWS", "MAX_SPECIFIC_FORCE", "MAX_ANGULAR_VELOCITY", "UNIFORM_TOLERANCE", "Z_UP_LIMIT"]

#: Required columns, in file order.
REQUIRED_COLUMNS = ("time_s", "f_x_mps2", "f_y_mps2", "f_z_mps2",
                    "omega_x_radps", "omega_y_radps", "omega_z_radps")
#: Optional columns, in file order.
OPTIONAL_COLUMNS = ("roll_rad", "pitch_rad", "yaw_rad", "speed_mps", "x_m", "y_m")
#: Fewest rows a recording may have.
MIN_ROWS = 10
#: Largest relative deviation of a time step from the median step [-].
UNIFORM_TOLERANCE = 0.01
#: Largest mean ``f_z_mps2`` of a z-down recording [m/s^2]: with z down gravity gives about -9.81
#: on average over any drive (vertical accelerations of a car average out), so a mean above +g/2
#: means the z axis points up.
Z_UP_LIMIT = 9.81 / 2

_GROUPS = {"attitude": ("roll_rad", "pitch_rad", "yaw_rad"), "speed": ("speed_mps",),
           "position": ("x_m", "y_m")}
_META_KEY = b"motioncue"


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".parquet", ".pq"):
        return "parquet"
    raise ConfigError("path", str(path), "a file ending in .csv, .parquet or .pq")


def write_recording(scenario: Scenario, path) -> Path:
    """Write ``scenario`` to ``path`` (.csv or .parquet/.pq) in the layout above.

    Returns
    -------
    Path
        The path written.
    """
    import pandas as pd

    path = Path(path)
    kind = _format(path)
    data = {"time_s": scenario.t}
    for k, axis in enumerate("xyz"):
        data[f"f_{axis}_mps2"] = scenario.f[:, k]
    for k, axis in enumerate("xyz"):
        data[f"omega_{axis}_radps"] = scenario.omega[:, k]
    if scenario.attitude is not None:
        for k, name in enumerate(_GROUPS["attitude"]):
            data[name] = scenario.attitude[:, k]
    if scenario.speed is not None:
        data["speed_mps"] = scenario.speed
    if scenario.position is not None:
        data["x_m"] = scenario.position[:, 0]
        data["y_m"] = scenario.position[:, 1]
    frame = pd.DataFrame(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "csv":
        frame.to_csv(path, index=False, float_format="%.17g")
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(frame, preserve_index=False)
        meta = json.dumps({"name": scenario.name, "description": scenario.description,
                           "parameters": scenario.parameters})
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), _META_KEY: meta.encode()})
        pq.write_table(table, path)
    return path


def _numeric(frame, column: str, source: str) -> np.ndarray:
    import pandas as pd

    raw = frame[column]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna().to_numpy() & ~raw.isna().to_numpy()
    if bad.any():
        row = int(np.argmax(bad))
        raise InputDataError(column, "is not a number", row=row, value=raw.iloc[row], source=source)
    arr = values.to_numpy(dtype=float)
    finite = np.isfinite(arr)
    if not finite.all():
        row = int(np.argmin(finite))
        raise InputDataError(column, "is NaN or infinite", row=row, value=float(arr[row]), source=source)
    return arr


def read_recording(path, dt: float | None = None) -> Scenario:
    """Read a recording (.csv or .parquet/.pq) into a :class:`Scenario`.

    Parameters
    ----------
    path : str or Path
    dt : float, optional
        If given, resample onto a uniform grid with this step [s] by linear interpolation
        (the time column must still increase strictly). If None, the time column must be
        uniform within 1 % of its median step; the scenario then uses the exact uniform grid
        ``t0 + k * (t_end - t0) / (n - 1)``.

    Raises
    ------
    InputDataError
        For any of the problems listed in the module documentation.
    ConfigError
        For an unknown file extension or a bad ``dt``.
    FileNotFoundError
        If the file does not exist.
    """
    import pandas as pd

    path = Path(path)
    kind = _format(path)
    source = path.name
    if not path.exists():
        raise FileNotFoundError(f"recording {str(path)!r} does not exist")
    meta = {}
    if kind == "csv":
        try:
            frame = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""],
                                skipinitialspace=True)
        except pd.errors.EmptyDataError:
            raise InputDataError("time_s", "is missing: the file is empty (header row 0)",
                                 source=source) from None
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        raw_meta = (table.schema.metadata or {}).get(_META_KEY)
        if raw_meta:
            meta = json.loads(raw_meta.decode())
        frame = table.to_pandas()
    frame.columns = [str(c).strip() for c in frame.columns]
    if kind == "csv" and len(frame.columns) == 1 and ";" in frame.columns[0]:
        raise InputDataError("header row", "is separated by semicolons (';'); the layout is "
                             "comma-separated with '.' as decimal point", source=source)
    for column in REQUIRED_COLUMNS:
        if column not in frame.columns:
            raise InputDataError(column, f"is missing from the header row (row 0 of the file); "
                                 f"found {list(frame.columns)}", source=source)
    known = set(REQUIRED_COLUMNS) | set(OPTIONAL_COLUMNS)
    extra = [c for c in frame.columns if c not in known]
    if extra:
        warnings.warn(f"{source}: ignoring unknown columns {extra}", UserWarning, stacklevel=2)
    n = len(frame)
    if n < MIN_ROWS:
        raise InputDataError("time_s", f"has only {n} data rows (rows 0 to {n - 1}), at least "
                             f"{MIN_ROWS} are needed", source=source)
    cols = {c: _numeric(frame, c, source) for c in REQUIRED_COLUMNS}
    groups = {}
    for group, names in _GROUPS.items():
        present = [c for c in names if c in frame.columns]
        if present and len(present) != len(names):
            missing = [c for c in names if c not in frame.columns]
            raise InputDataError(missing[0], f"is missing from the header row (row 0 of the file) "
                                 f"while {present} are present: give all of {list(names)} or none",
                                 source=source)
        if present:
            groups[group] = np.column_stack([_numeric(frame, c, source) for c in names])
    t = cols["time_s"]
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 1
        raise InputDataError("time_s", f"does not increase (previous row {float(t[row - 1]):g} s)",
                             row=row, value=float(t[row]), source=source)
    for prefix, limit, unit in (("f", MAX_SPECIFIC_FORCE, "m/s^2"), ("omega", MAX_ANGULAR_VELOCITY, "rad/s")):
        for axis in "xyz":
            column = f"{prefix}_{axis}_{'mps2' if prefix == 'f' else 'radps'}"
            over = np.abs(cols[column]) > limit
            if over.any():
                row = int(np.argmax(over))
                raise InputDataError(column, f"exceeds {limit:g} {unit} in magnitude (check the units)",
                                     row=row, value=float(cols[column][row]), source=source)
    mean_fz = float(np.mean(cols["f_z_mps2"]))
    if mean_fz > Z_UP_LIMIT:
        raise InputDataError("f_z_mps2", f"averages {mean_fz:+.2f} m/s^2: the z axis points up; motioncue's "
                             "vehicle frame is x forward, y right, z down (about -9.81 at rest): negate the "
                             "y and z columns of force and angular velocity", source=source)
    median = float(np.median(steps))
    f = np.column_stack([cols["f_x_mps2"], cols["f_y_mps2"], cols["f_z_mps2"]])
    omega = np.column_stack([cols["omega_x_radps"], cols["omega_y_radps"], cols["omega_z_radps"]])
    extra_arrays = {"attitude": groups.get("attitude"),
                    "speed": groups["speed"][:, 0] if "speed" in groups else None,
                    "position": groups.get("position")}
    if dt is None:
        off = np.abs(steps - median) > UNIFORM_TOLERANCE * median
        if off.any():
            row = int(np.argmax(off)) + 1
            raise InputDataError(
                "time_s", f"is not uniformly sampled: step {steps[row - 1]:.6g} s before this row, "
                f"median step {median:.6g} s (tolerance {UNIFORM_TOLERANCE:.0%}); resample it "
                "explicitly with --resample (motioncue run/compare) or read_recording(path, dt=...)",
                row=row, value=float(t[row]), source=source)
        grid = np.linspace(t[0], t[-1], n)
        scenario = Scenario(name=meta.get("name", path.stem), t=grid, f=f, omega=omega,
                            description=meta.get("description", f"recording {source}"),
                            parameters=meta.get("parameters", {}), **extra_arrays)
        return scenario
    # Explicit resampling: build on the raw (increasing, maybe irregular) time base.
    from .._validate import positive_float

    step = positive_float("dt", dt, unit="s")
    if step < median / 100 or step > t[-1] - t[0]:
        raise ConfigError("dt", dt, f"a step in [{median / 100:g}, {t[-1] - t[0]:g}] s "
                          f"(the recording's median step is {median:g} s)")
    count = int(np.floor((t[-1] - t[0]) / step * (1 + 1e-12))) + 1
    grid = t[0] + step * np.arange(count)

    def interp(arr):
        if arr is None:
            return None
        if arr.ndim == 1:
            return np.interp(grid, t, arr)
        return np.column_stack([np.interp(grid, t, arr[:, k]) for k in range(arr.shape[1])])

    return Scenario(name=meta.get("name", path.stem), t=grid, f=interp(f), omega=interp(omega),
                    description=meta.get("description", f"recording {source}, resampled to {step:g} s"),
                    parameters=meta.get("parameters", {}),
                    **{k: interp(v) for k, v in extra_arrays.items()})
