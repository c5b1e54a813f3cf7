"""The mutation check (`python -m tests.mutation`) still applies: every mutant's patch text
occurs exactly once in its file of the package, the replacement differs from it, and the
patched file compiles. A refactor that moves a mutant's code fails here, in the default tier,
instead of stopping the (slow, not routinely run) mutation check or silently disabling it."""

import pytest
from mutation import FAST, MUTANTS, PACKAGE, ROOT, patch_problem


def test_mutant_names_are_unique():
    names = [m[0] for m in MUTANTS]
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m[0] for m in MUTANTS])
def test_mutant_applies_exactly_once(mutant):
    assert patch_problem(mutant) is None


def test_a_broken_patch_is_reported(tmp_path):
    """The check itself: a patch text that occurs twice or not at all, an unchanged
    replacement, and a replacement that does not compile are each reported."""
    package = tmp_path / "springwing_jax"
    package.mkdir()
    (package / "m.py").write_text("x = 1\ny = 1\nz = 2\n")
    assert patch_problem(("ok", "m.py", "z = 2", "z = 3"), package) is None
    for mutant, fragment in [(("twice", "m.py", "= 1", "= 3"), "occurs 2 times"),
                             (("absent", "m.py", "w = 4", "w = 5"), "occurs 0 times"),
                             (("same", "m.py", "z = 2", "z = 2"), "replacement is"),
                             (("syntax", "m.py", "z = 2", "z = (2"), "does not compile"),
                             (("nofile", "n.py", "z = 2", "z = 3"), "does not exist")]:
        problem = patch_problem(mutant, package)
        assert problem is not None and fragment in problem, (mutant, problem)


def test_fast_subset_names_existing_tests():
    """The subset the mutants run against names test files that exist and test functions
    defined in them (a renamed file or test would make every run a pytest usage error)."""
    assert PACKAGE.is_dir()
    for test in FAST:
        file, function = test.split("::")
        assert (ROOT / file).is_file(), test
        assert f"def {function.split('[')[0]}(" in (ROOT / file).read_text(), test
