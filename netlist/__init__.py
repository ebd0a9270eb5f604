"""Text and data, the bottom layers: shared utilities (``errors``, ``units``, ``fileio``,
``limits``), the SPICE language and circuit data model (``expr``, ``templates``, ``model``,
``blocks``, ``reader``, ``writer``, ``flatten``, obstacle ``maps``), and, above the device
models, the map-to-circuit compiler (``compile_map``, ``mos_gates``, ``terrain``).
The layers are listed in pyproject.toml and checked by tests/test_layers.py.
"""
