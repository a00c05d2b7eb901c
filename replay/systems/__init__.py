"""One home per system: ``replay/systems/<name>/`` holds everything that is that system's.

Each folder has the same module roles (where the system has them): ``problem.py`` (the
:class:`~gaitdata.problems.ProblemSpec` and its constants), ``physics.py`` (the vectorised core),
``simulator.py`` (the :class:`~replay.simulator.Simulator` the registry names), ``env.py`` (the
gymnasium Env), ``protocol.py`` (the paper's protocol), ``record.py`` (sessions written as bags or
datasets), ``report.py`` (report hooks and figures) and ``demo.py`` (``gait demo NAME``). Systems
reach the generic code only through the registry (pyproject's ``gaitdata.*`` entry points): no
module outside a system's folder names it.

- ``knee_fsm`` — papers/offline-policy-iteration-knee-prosthesis.txt
- ``ankle_aan`` — papers/rl-aan-gait-training-adhdp.txt
- ``hip_lift`` — papers/therapist-taught-gmm-gmr-foot-drop.txt
- ``force_field`` — papers/bayesian-optimization-aan-upper-limb.txt
- ``transtibial`` — papers/il-vs-rl-transtibial-prosthesis-mujoco.txt
"""

__all__: list[str] = []
