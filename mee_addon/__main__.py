"""``python -m mee_addon``: the engine's command line."""

from .cli import main
from .process_exit import exit_process

exit_process(main())
