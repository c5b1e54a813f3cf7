"""The Typer application every command module registers on."""

import typer

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Fast, exact, differentiable spring-wing flapping-flight physics.",
)


@app.callback()
def _root():
    """Fast, exact, differentiable spring-wing flapping-flight physics."""
