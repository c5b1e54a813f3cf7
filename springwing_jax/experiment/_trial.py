"""One measured trial: a text file of time, motor angle and wing angle, read into SI units.

Lynch et al. (2021, "Robophysical experiment design") record the motor and wing angles with two
optical encoders of 4096 counts per revolution at 1 kHz and save them as text files. A trial
file here is either a CSV (or whitespace-separated) table with a header naming its columns, or a
whitespace- or comma-separated table without a header whose first three columns are time, motor
angle and wing angle in that order. Lines starting with `#` are comments.
"""

import io
import math
from pathlib import Path

import equinox as eqx
import numpy as np

TIME_UNITS = {"s": 1.0, "ms": 1e-3}
ANGLE_UNITS = ("deg", "rad", "counts")
DEFAULT_COLUMNS = ("time", "motor", "wing")


class TrialError(ValueError):
    """A trial that cannot be analysed; the message starts with the file's name."""


class TrialFormat(eqx.Module):
    """How a trial file is laid out and in which units.

    **Fields:**

    - `columns`: header names of the time, motor-angle and wing-angle columns.
    - `time_unit`: `"s"` or `"ms"`.
    - `angle_unit`: `"deg"`, `"rad"` or `"counts"` (encoder counts).
    - `counts_per_rev`: encoder counts per revolution, for `angle_unit="counts"`.
    """

    columns: tuple[str, str, str] = DEFAULT_COLUMNS
    time_unit: str = "s"
    angle_unit: str = "deg"
    counts_per_rev: float = 4096.0

    def __check_init__(self):
        if len(self.columns) != 3 or any(not str(c).strip() for c in self.columns):
            raise ValueError(f"--columns needs three names TIME,MOTOR,WING, got {self.columns!r}")
        if len(set(self.columns)) != 3:
            raise ValueError(f"--columns names must differ, got {','.join(self.columns)}")
        if self.time_unit not in TIME_UNITS:
            raise ValueError(f"--time-unit must be s or ms, got {self.time_unit!r}")
        if self.angle_unit not in ANGLE_UNITS:
            raise ValueError(f"--angle-unit must be deg, rad or counts, got {self.angle_unit!r}")
        cpr = self.counts_per_rev
        if not (isinstance(cpr, int | float) and math.isfinite(cpr) and cpr > 0):
            raise ValueError(f"--counts-per-rev must be a positive number, got {cpr!r}")

    def radians(self, values):
        """Angles in this format's unit converted to radians."""
        if self.angle_unit == "deg":
            return np.deg2rad(values)
        if self.angle_unit == "counts":
            return values * (2 * np.pi / self.counts_per_rev)
        return values


class Trial(eqx.Module):
    """A trial in SI units: `time` (s), `motor` and `wing` angles (rad), sample by sample.

    `motor_amplitude` (deg) and `frequency` (Hz) are the NOMINAL drive, the one the experiment
    was asked to run (from a manifest or the file name); NaN when unknown. `source` names the
    file (or is empty for arrays given directly).
    """

    time: np.ndarray
    motor: np.ndarray
    wing: np.ndarray
    source: str = ""
    motor_amplitude: float = math.nan
    frequency: float = math.nan

    def __check_init__(self):
        where = f"{self.source}: " if self.source else ""
        shapes = {np.shape(self.time), np.shape(self.motor), np.shape(self.wing)}
        if len(shapes) != 1 or np.ndim(self.time) != 1:
            raise TrialError(f"{where}time, motor and wing must be 1-D arrays of one length")
        for name in ("time", "motor", "wing"):
            values = np.asarray(getattr(self, name))
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise TrialError(f"{where}{name} has a NaN/inf value at sample {bad[0] + 1}")
        step = np.diff(np.asarray(self.time))
        if np.any(step == 0):
            i = int(np.flatnonzero(step == 0)[0])
            raise TrialError(f"{where}duplicated time {self.time[i]:g} s at samples {i + 1} "
                             f"and {i + 2}")
        if np.any(step < 0):
            i = int(np.flatnonzero(step < 0)[0])
            raise TrialError(f"{where}time is not increasing at sample {i + 2} "
                             f"({self.time[i + 1]:g} s after {self.time[i]:g} s)")


def _is_number(token):
    try:
        float(token)
    except ValueError:
        return False
    return True


def _split(line, comma):
    return [t.strip() for t in line.split(",")] if comma else line.split()


def read_trial(path, fmt=TrialFormat(), *, motor_amplitude=math.nan, frequency=math.nan):
    """Read one trial file into a `Trial` (seconds and radians).

    **Arguments:**

    - `path`: the text file.
    - `fmt`: a `TrialFormat` (column names and units).
    - `motor_amplitude`, `frequency`: the nominal drive (deg, Hz) to attach, if known.

    **Returns:** a `Trial`. Raises `TrialError` naming the file, the line and the problem for a
    missing column, a non-numeric or non-finite value, or a time column that does not increase.
    """
    path = Path(path)
    name = path.name
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise TrialError(f"{name}: not a UTF-8 text file") from None
    except OSError as err:
        raise TrialError(f"{name}: cannot read ({err.strerror or type(err).__name__})") from None
    lines = [(i + 1, raw.strip()) for i, raw in enumerate(text.splitlines())]
    lines = [(n, s) for n, s in lines if s and not s.startswith("#")]
    if not lines:
        raise TrialError(f"{name}: no data lines")
    comma = "," in lines[0][1]
    first = _split(lines[0][1], comma)
    if all(_is_number(t) for t in first):
        index = (0, 1, 2)
        labels = DEFAULT_COLUMNS
        width = len(first)
        if width < 3:
            raise TrialError(f"{name}: line {lines[0][0]} has {width} columns; a trial without "
                             "a header needs three (time, motor, wing)")
    else:
        header = [h.strip().strip('"') for h in first]
        missing = [c for c in fmt.columns if c not in header]
        if missing:
            raise TrialError(f"{name}: column {missing[0]!r} not found (header has: "
                             f"{', '.join(header)}; use --columns TIME,MOTOR,WING)")
        index = tuple(header.index(c) for c in fmt.columns)
        labels = fmt.columns
        width = len(header)
        lines = lines[1:]
        if not lines:
            raise TrialError(f"{name}: no data lines after the header")
    try:  # fast path; on any problem the line-by-line pass below names it
        data = np.loadtxt(io.StringIO("\n".join(line for _, line in lines)),
                          delimiter="," if comma else None, usecols=index, ndmin=2)
        if data.shape != (len(lines), 3) or not np.all(np.isfinite(data)):
            raise ValueError
    except ValueError:
        data = _parse_lines(name, lines, comma, width, index, labels)
    time = data[:, 0] * TIME_UNITS[fmt.time_unit]
    step = np.diff(time)
    if np.any(step <= 0):
        i = int(np.flatnonzero(step <= 0)[0])
        what = "duplicated time" if step[i] == 0 else "time goes backwards"
        raise TrialError(f"{name}: line {lines[i + 1][0]}: {what} ({data[i + 1, 0]:g} after "
                         f"{data[i, 0]:g} {fmt.time_unit}); time must increase")
    return Trial(time, fmt.radians(data[:, 1]), fmt.radians(data[:, 2]), source=name,
                 motor_amplitude=float(motor_amplitude), frequency=float(frequency))


def _parse_lines(name, lines, comma, width, index, labels):
    """Parse data lines one by one, raising `TrialError` at the first bad value."""
    data = np.empty((len(lines), 3))
    for row, (number, line) in enumerate(lines):
        tokens = _split(line, comma)
        if len(tokens) < width:
            raise TrialError(f"{name}: line {number} has {len(tokens)} columns, expected {width}")
        for j, (col, label) in enumerate(zip(index, labels)):
            try:
                value = float(tokens[col])
            except ValueError:
                raise TrialError(f"{name}: line {number}, column {label!r}: {tokens[col]!r} "
                                 "is not a number") from None
            if not math.isfinite(value):
                raise TrialError(f"{name}: line {number}, column {label!r}: {tokens[col]} "
                                 "(NaN/inf) value")
            data[row, j] = value
    return data
