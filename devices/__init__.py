"""Device models: each kind of element as one group of arrays (resistors, capacitors,
sources, B sources and their PWL laws, MOSFETs), the cell model and its calibration. Above
the data model (``cnnpath.netlist``), below the engine: nothing here imports ``mna`` or
``flows``.
"""
