"""Real gait-lab recordings -> offline learners -> open-loop validation on held-out cycles.

``gait demo real-gait`` (:mod:`.demo`): a Vicon C3D treadmill trial and the OpenSim gait cycles of
a MATLAB file (``../shared/data/gait/``, both MIT; mappings and attribution in
``datasets/real-gait/``) -> cycles per side -> behaviour
cloning of the ankle moment and GMR of the angles over gait phase -> leave-one-cycle-out and
cross-lab validation, Winter's normative bands. The problem ``real-gait`` (:mod:`.problem`) is
open-loop only: its gates are on held-out data (``gait replay POLICY --dataset HELD_OUT``).
"""

from __future__ import annotations

from replay.systems.real_gait.problem import MAE_LIMIT_NM_PER_KG, REAL_GAIT, open_loop_gates

__all__ = ["MAE_LIMIT_NM_PER_KG", "REAL_GAIT", "open_loop_gates"]
