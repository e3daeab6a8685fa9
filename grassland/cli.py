"""The ``grassland`` command: the application's commands and the field's, composed here.

The field layer stands above the application (it plans flights with the application's
registry), so neither may name the other's command line: this module, above both, puts them
together. ``field``'s parser (:mod:`grassland.field.cli`) is light; its planning loads when it
runs.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from types import ModuleType

from grassland.app import cli as app_cli
from grassland.field import cli as field_cli


def _field() -> ModuleType:
    return field_cli


#: The help line of the field's command (its parser is :mod:`grassland.field.cli`).
FIELD_HELP = "plan restoration flights from a GeoJSON map (field plan)"

#: Every subcommand beside solve, verify and generate.
COMMANDS: dict[str, app_cli.Command] = {
    **app_cli.APP_COMMANDS,
    "field": app_cli.Command(FIELD_HELP, _field),
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``grassland`` command line; returns the exit status."""
    return app_cli.main(argv, COMMANDS)


if __name__ == "__main__":
    sys.exit(main())
