"""The ``quadruped-dyn`` command line, one module per subcommand (docs/cli.md).

The top layer of the project: it may import the engine core, the planners and the analysis;
nothing imports it.
"""

from quadruped_dyn.cli.main import main

__all__ = ["main"]
