"""Subcommands of the ``eso-offboard`` CLI, one module each (see :mod:`eso_offboard.cli`)."""
