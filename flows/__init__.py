"""The top layers: the chip's controller and path algorithm, speed measurement, estimates,
pictures and sweeps, then the interfaces: the click CLI (``cli``, ``cmd_*``) and the Python
API (``api``, re-exported by ``cnnpath``). Flows drive the engine (``cnnpath.mna``) through its
public names only.
"""
