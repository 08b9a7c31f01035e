"""``python -m swarmfield``: the same as the ``swarmfield`` command."""

from swarmfield.cli import main

main()
