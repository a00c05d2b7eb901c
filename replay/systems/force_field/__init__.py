"""force-field: the upper-limb assist-as-needed force field of
papers/bayesian-optimization-aan-upper-limb.txt (stiffness lambda per trial by GP + PI).

Modules: problem, physics, simulator, env, protocol, record, report, demo (see
replay.systems). Importing this package imports nothing heavy.
"""

__all__: list[str] = []
