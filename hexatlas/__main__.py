"""`python -m hexatlas` is the `hexatlas` command."""
from .cli import run

run()
