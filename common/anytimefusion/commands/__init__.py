"""Sub-commands of the ``anytimefusion`` CLI, one module each.

A module here defines ``NAME`` (the sub-command), ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int``. ``anytimefusion.cli`` discovers them, so adding a command touches no
other file.
"""
