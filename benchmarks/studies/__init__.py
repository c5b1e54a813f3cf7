"""One-off investigations: each answered one question about the engine or the sweep, and its
answer is recorded in `benchmarks/README.md` ("Studies"). Run one with
`python -m benchmarks.studies.NAME --help`; none is part of `python -m benchmarks`.
"""


def print_help_if_asked(doc, argv):
    """For the studies that read bare positional arguments: `-h`/`--help` prints `doc` and
    exits."""
    import sys

    if {"-h", "--help"} & set(argv[1:]):
        print(doc)
        sys.exit(0)
