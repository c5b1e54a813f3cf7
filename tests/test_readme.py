"""The numbers the README prints are the numbers the package prints.

The README's Python example is run as written and its printed values compared with those in its
`# ...` comment; the `springwing resonance` command of its command-line section is run as written
and compared with the values the text after it reports, in the README and in the documentation
site's Getting started page (`docs/getting-started.md`), which show the same command. All are
parsed from the files, so an edit or a change of the engine that breaks them fails here. A value
written with d decimals must agree to half a unit in its last place. (The tutorials' numbers are
checked when they are executed: `tests/test_docs.py`.)
"""

import contextlib
import io
import json
import re
import shlex
from pathlib import Path

import pytest
from helpers import cli

# Runs the README's example (a point solve and a resonance search, compiled) and its command.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
GETTING_STARTED = (ROOT / "docs" / "getting-started.md").read_text()


def _agrees(value, written):
    mantissa, _, exponent = written.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    unit = 10.0 ** (int(exponent or 0) - decimals)
    return abs(float(value) - float(written)) <= 0.5 * unit * (1 + 1e-9)


def test_python_example_prints_the_readme_numbers():
    block = re.search(r"```python\n(.*?)```", README, re.S)
    assert block, "README.md has no ```python block"
    code = block.group(1)
    printed = re.search(r"^print\(.*\)\s*#\s*([-0-9.e ]+)$", code, re.M)
    assert printed, "the README example has no `print(...)  # numbers` line"
    written = printed.group(1).split()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    values = out.getvalue().split()
    assert len(values) == len(written), (values, written)
    for value, expected in zip(values, written):
        assert _agrees(value, expected), (value, expected)


def _command(name, text=README):
    """The first `springwing NAME ...` command of the shell blocks of `text` (the README),
    continuation lines joined, as an argument list."""
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        joined = block.replace("\\\n", " ")
        for line in joined.splitlines():
            line = line.split(" #")[0].strip()
            if line.startswith(f"springwing {name} "):
                return shlex.split(line)[1:]
    raise AssertionError(f"shows no `springwing {name}` command")


@pytest.mark.parametrize("where", ["README.md", "docs/getting-started.md"])
def test_resonance_command_reports_the_readme_numbers(capsys, where):
    text = README if where == "README.md" else GETTING_STARTED
    argv = _command("resonance", text)
    assert "--json" in argv
    code, out, err = cli(argv, capsys)
    assert code == 0, err
    got = json.loads(out)
    para = re.search(r"The `resonance` command above reports(.*?)\n\n", text, re.S)
    assert para, f"{where}: the paragraph on the resonance command's output is missing"
    text = para.group(1)
    # `output_name = value` pairs (snake_case: `Q = 0.18 N + 1.11` is the paper's fit and
    # `N = 5.26` is checked below against `weis_fogh`).
    reported = {k: v for k, v in re.findall(r"`(\w+) = ([0-9.]+)", text) if "_" in k}
    assert {"resonant_frequency", "peak_gain", "quality_factor"} <= set(reported), reported
    for key, written in reported.items():
        assert _agrees(got[key], written), (key, got[key], written)
    # The paper's Q fit at the resonant N, and the paper's polynomial estimator.
    fit = re.search(r"gives ([0-9.]+) at the resonant\s+`N = ([0-9.]+)`", text)
    assert fit, text
    assert _agrees(got["quality_factor_paper_fit"], fit.group(1))
    assert _agrees(got["weis_fogh"], fit.group(2))
    poly = re.search(r"nearest the peak\): ([0-9.]+) Hz", text)
    assert poly, text
    assert _agrees(got["polyfit_resonant_frequency"], poly.group(1))
    width = re.search(r"only ([0-9.]+) Hz wide at half maximum", text)
    assert width, text
    assert _agrees(got["upper_frequency"] - got["lower_frequency"], width.group(1))


def test_self_excited_command_reports_the_readme_numbers(capsys):
    """The README's `springwing self-excited` command (the hawkmoth's mechanics, no sine drive)
    prints the regime, frequency, amplitude, power, Floquet modulus and onset its text reports."""
    argv = _command("self-excited", README)
    code, out, err = cli(argv, capsys)
    assert code == 0, err
    got = json.loads(out)
    para = re.search(r"The limit cycle is found by autonomous shooting(.*?)\n\n", README, re.S)
    assert para, "the paragraph on the self-excited command's output is missing"
    text = " ".join(para.group(1).split())
    found = re.search(r"`(\w+)` at ([0-9.]+) Hz .*? wing amplitude ([0-9.]+) rad, mean muscle "
                      r"power ([0-9.e-]+) W, (\w+) \(Floquet modulus ([0-9.]+),.*?"
                      r"`onset_time_to_peak` ([0-9.]+) ms", text)
    assert found, text
    regime, freq, amp, power, stability, modulus, onset = found.groups()
    assert got["regime"] == regime and got["stability"] == stability
    for key, written in (("frequency", freq), ("wing_amplitude", amp), ("mean_power", power),
                         ("floquet_modulus", modulus)):
        assert _agrees(got[key], written), (key, got[key], written)
    assert _agrees(got["onset_time_to_peak"] * 1e3, onset)
