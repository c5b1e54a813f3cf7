"""`springwing`: the command-line face of the package. Thin: parse, call the public API, format.

Every bad argument ends in one line `springwing: error: ...` on stderr and exit status 2.
"""

import os
import sys

try:  # typer >= 0.25 vendors click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
except ImportError:  # pragma: no cover
    from click.exceptions import ClickException, NoArgsIsHelpError

from ._app import app
from ._common import UserError


def main(argv=None):
    """Console-script entry point: one-line errors and exit status 2 for bad input."""
    try:
        app(args=argv, standalone_mode=False, prog_name="springwing")
    except UserError as err:
        print(f"springwing: error: {err}", file=sys.stderr)
        sys.exit(2)
    except NoArgsIsHelpError as err:
        print(err.ctx.get_help() if err.ctx else "usage: springwing COMMAND [OPTIONS]")
        sys.exit(2)
    except ClickException as err:
        print(f"springwing: error: {err.format_message()}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("springwing: interrupted", file=sys.stderr)
        sys.exit(130)


def run():
    """The `springwing` console script: `main`, then exit WITHOUT interpreter teardown.

    Tearing down JAX's runtime (thread pools, compiled executables) costs about 0.3 s at every
    exit, a tenth of a cold `springwing point`. Every command has finished its work and closed
    its files (and any dask cluster) when `main` returns, so the process flushes its streams
    and ends with `os._exit`. In-process callers (tests, notebooks) use `main`, which returns.
    """
    code = 0
    try:
        main()
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
        if isinstance(exit_.code, str):
            print(exit_.code, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)



# Command groups: each module registers its commands on `app` (one line per module).
from . import (  # noqa: E402, F401
    analyses,
    continuation,
    dynamics,
    experiment,
    figures,
    fit,
    plot,
    point,
    selfexcited,
    sweep,
)
