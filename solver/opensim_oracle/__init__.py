"""OpenSim as the oracle, run in a process of its own.

The ``opensim`` wheel bundles its own CasADi (3.7) whose shared libraries clash with
CasADi 3.8 loaded in the same process (``undefined symbol`` at import, whichever is
imported first). Everything that needs OpenSim therefore lives in this package, which
never imports :mod:`casadi`, and runs as ``python -m solver.opensim_oracle TASK IN OUT``:
``IN`` is a JSON request, ``OUT`` an ``.npz`` of results.
:func:`solver.opensim_oracle.client.run_oracle` is the caller's side.
"""
