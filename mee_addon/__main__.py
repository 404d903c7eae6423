"""``python -m mee_addon``: the engine's command line."""

from .cli import main
from .process_exit import run_and_exit

run_and_exit(main)
