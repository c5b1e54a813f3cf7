"""The nominal drive of each trial in a folder: from a manifest, else from the file's name.

Lynch et al. (2021, "Robophysical experiment design") ran one trial per pair of motor amplitude
(10-65 deg) and drive frequency (0.5-4 Hz). A folder of trials says which trial had which drive
in one of three ways, taken in this order of precedence:

1. `trials.csv` in the folder, with columns `file`, `motor_amplitude` (deg), `frequency` (Hz);
2. else `trials.toml`, an array of tables `[[trial]]` with keys `file`, `motor_amplitude`,
   `frequency`;
3. for a trial file the manifest does not list (or when there is no manifest), its name, of the
   form `*_A<deg>_f<Hz>.<ext>`, for example `run3_A30_f0.85.csv`.

Trial files are the `.csv`, `.txt` and `.dat` files of the folder (the manifest excepted) and
every file the manifest lists.
"""

import csv
import math
import re
import tomllib
from pathlib import Path

import equinox as eqx

from ._trial import TrialError

MANIFESTS = ("trials.csv", "trials.toml")
TRIAL_SUFFIXES = (".csv", ".txt", ".dat")
_NAME = re.compile(r"_A(?P<amp>[0-9]+(?:\.[0-9]*)?)_f(?P<freq>[0-9]+(?:\.[0-9]*)?)\.[^.]+$")


class FolderError(ValueError):
    """A problem with the folder as a whole (an unreadable manifest); nothing is analysed."""


class Drive(eqx.Module):
    """The nominal drive of one trial file: `motor_amplitude` (deg), `frequency` (Hz), and where
    it came from (`origin`: the manifest's name or `"file name"`)."""

    path: Path
    motor_amplitude: float
    frequency: float
    origin: str


def drive_from_name(path):
    """`(motor_amplitude, frequency)` from a name `*_A<deg>_f<Hz>.<ext>`, or None."""
    m = _NAME.search(Path(path).name)
    if m is None:
        return None
    return float(m["amp"]), float(m["freq"])


def _number(value, manifest, where, key):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise FolderError(f"{manifest}: {where}: {key} {value!r} is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise FolderError(f"{manifest}: {where}: {key} must be a positive number, got {value!r}")
    return x


def _rows(path):
    """`(where, file, motor_amplitude, frequency)` rows of a manifest."""
    name = path.name
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise FolderError(f"{name}: cannot read ({type(err).__name__})") from None
    need = ("file", "motor_amplitude", "frequency")
    if path.suffix == ".csv":
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        reader = csv.DictReader(lines, skipinitialspace=True)
        fields = [f.strip() for f in reader.fieldnames or ()]
        reader.fieldnames = fields
        for key in need:
            if key not in fields:
                raise FolderError(f"{name}: column {key!r} not found (header has: "
                                  f"{', '.join(fields) or 'nothing'})")
        rows = [(f"row {i + 1}", r["file"], r["motor_amplitude"], r["frequency"])
                for i, r in enumerate(reader)]
    else:
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise FolderError(f"{name}: not valid TOML ({err})") from None
        entries = table.get("trial")
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            raise FolderError(f"{name}: expected an array of tables [[trial]] with keys "
                              "file, motor_amplitude, frequency")
        rows = []
        for i, e in enumerate(entries):
            for key in need:
                if key not in e:
                    raise FolderError(f"{name}: [[trial]] {i + 1}: missing key {key!r}")
            rows.append((f"[[trial]] {i + 1}", e["file"], e["motor_amplitude"], e["frequency"]))
    out = []
    for where, file, amp, freq in rows:
        if not isinstance(file, str) or not file.strip():
            raise FolderError(f"{name}: {where}: file must be a file name, got {file!r}")
        out.append((file.strip(), _number(amp, name, where, "motor_amplitude"),
                    _number(freq, name, where, "frequency")))
    return out


def folder_drives(folder):
    """The trial files of `folder` and their nominal drives.

    **Returns:** `(drives, problems)`: a list of `Drive` for the trials whose drive is known, and
    a list of `TrialError` for trial files that have none (neither listed in the manifest nor
    named `*_A<deg>_f<Hz>.<ext>`) or that the manifest lists but that do not exist. Raises
    `FolderError` for an unreadable manifest.
    """
    folder = Path(folder)
    manifest = next((folder / m for m in MANIFESTS if (folder / m).is_file()), None)
    listed = {}
    if manifest is not None:
        for file, amp, freq in _rows(manifest):
            if file in listed:
                raise FolderError(f"{manifest.name}: file {file!r} is listed twice")
            listed[file] = (amp, freq)
    files = sorted(p.name for p in folder.iterdir() if p.is_file()
                   and p.suffix.lower() in TRIAL_SUFFIXES and p.name not in MANIFESTS)
    drives, problems = [], []
    for file in sorted(set(files) | set(listed)):
        path = folder / file
        if file in listed:
            if not path.is_file():
                problems.append(TrialError(f"{file}: listed in {manifest.name} but not found"))
                continue
            amp, freq = listed[file]
            drives.append(Drive(path, amp, freq, manifest.name))
            continue
        from_name = drive_from_name(file)
        if from_name is None:
            where = (f"not listed in {manifest.name}, and its" if manifest
                     else "no manifest, and its")
            problems.append(TrialError(
                f"{file}: drive unknown ({where} name is not *_A<deg>_f<Hz>.<ext>)"))
            continue
        drives.append(Drive(path, *from_name, "file name"))
    return drives, problems
