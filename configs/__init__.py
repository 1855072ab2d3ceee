"""The bundled configurations, installed as ``eso_offboard.configs`` (read with
:func:`eso_offboard.config.load_config` by name, e.g. ``default``, ``paper``)."""
