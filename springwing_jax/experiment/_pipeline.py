"""A trial file or a folder of trials, read, analysed and gathered into one Dataset.

In a folder, a trial that cannot be read or analysed is skipped and reported with its reason;
the others are analysed. Only when no trial is usable does the whole run fail.
"""

from pathlib import Path

import equinox as eqx

from .._steady import SolverConfig
from ._analyse import ProcessingOptions, analyse_trial
from ._dataset import trials_dataset
from ._drives import MANIFESTS, FolderError, drive_from_name, folder_drives
from ._trial import TrialError, TrialFormat, read_trial


class Skipped(eqx.Module):
    """A trial left out: its file name and the one-line reason."""

    source: str
    reason: str


class Analysed(eqx.Module):
    """The result of `analyse`: the `dataset`, the per-trial `analyses` and the `skipped`."""

    dataset: object
    analyses: tuple
    skipped: tuple


def _skip(err):
    source, _, reason = str(err).partition(": ")
    return Skipped(source, reason) if reason else Skipped("", source)


def _single_drive(path):
    """Nominal drive of a lone trial file: its folder's manifest, else its name."""
    drives, _ = folder_drives(path.parent) if any(
        (path.parent / m).is_file() for m in MANIFESTS) else ([], [])
    for d in drives:
        if d.path.name == path.name:
            return d.motor_amplitude, d.frequency
    from_name = drive_from_name(path.name)
    if from_name is None:
        raise TrialError(f"{path.name}: drive unknown (not in a trials.csv or trials.toml beside "
                         "it, and its name is not *_A<deg>_f<Hz>.<ext>)")
    return from_name


def analyse(path, rig, options=ProcessingOptions(), fmt=TrialFormat(), *,
            config=SolverConfig(), simulate=True):
    """Analyse a trial file or a folder of trials into a sweep-shaped Dataset.

    **Arguments:**

    - `path`: a trial file, or a folder of trial files (drives from `trials.csv`, `trials.toml`
      or the file names; see `folder_drives`).
    - `rig`: the `Rig`.
    - `options`: `ProcessingOptions`; `fmt`: the `TrialFormat` of the files.
    - `config`, `simulate`: the engine's settings, and whether to add its values at each fitted
      drive.

    **Returns:** an `Analysed`. Raises `TrialError` for a lone trial that cannot be analysed,
    `FolderError` for a folder with an unreadable manifest or without any usable trial.
    """
    path = Path(path)
    if not path.exists():
        raise TrialError(f"{path}: no such file or folder")
    skipped = []
    analyses = []
    if path.is_dir():
        drives, problems = folder_drives(path)
        skipped += [_skip(p) for p in problems]
        seen = {}
        for d in drives:
            key = (round(d.motor_amplitude, 9), round(d.frequency, 9))
            if key in seen:
                skipped.append(Skipped(d.path.name, f"same drive ({d.motor_amplitude:g} deg, "
                                       f"{d.frequency:g} Hz) as {seen[key]}"))
                continue
            try:
                trial = read_trial(d.path, fmt, motor_amplitude=d.motor_amplitude,
                                   frequency=d.frequency)
                analyses.append(analyse_trial(trial, rig, options))
            except TrialError as err:
                skipped.append(_skip(err))
                continue
            seen[key] = d.path.name
        if not analyses:
            why = "; ".join(f"{s.source}: {s.reason}" for s in skipped[:3]) or "no trial files"
            more = f" (and {len(skipped) - 3} more)" if len(skipped) > 3 else ""
            raise FolderError(f"{path}: no usable trial ({len(skipped)} skipped: {why}{more})")
    else:
        amp, freq = _single_drive(path)
        trial = read_trial(path, fmt, motor_amplitude=amp, frequency=freq)
        analyses.append(analyse_trial(trial, rig, options))
    ds = trials_dataset(analyses, rig, options=options, config=config, simulate=simulate,
                        skipped=[(s.source, s.reason) for s in skipped], source=path)
    return Analysed(ds, tuple(analyses), tuple(skipped))
