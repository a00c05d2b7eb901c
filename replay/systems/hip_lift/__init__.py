"""The hip-lift simulator (papers/therapist-taught-gmm-gmr-foot-drop.txt).

A treadmill walker whose affected (left) foot drops in swing, a rope from a TDE-impedance
controlled 2-DoF robot to a hip harness, a simulated therapist who demonstrates lifts, and the
robot imitating them from a learned policy.

- :class:`HipLiftBatch` / :class:`HipLiftConfig` / :class:`HipLiftRun` — the vectorised core
  (:mod:`.batch`; geometry in :mod:`.walker`, robot and controller in :mod:`.robot`, therapist in
  :mod:`.therapist`);
- :func:`record_sessions` — sessions as a real ROS bag (:mod:`.record`, needs rosbags);
- :mod:`.lfd` — the demonstrations' time-normalised cycles ξ = [Δx_p, ẋ_p,u, x_r] and the
  ``hip-lift.lfd_frames`` hook that ``gait fit gmr`` with an ``[lfd]`` table calls;
- :class:`~.simulator.HipLiftSimulator` — the registered `hip-lift` simulator (the contract),
  :mod:`.analysis` — Table I, Fig. 4, Fig. 5 and the summary, :mod:`.demo` — `gait demo hip-lift`.
"""

from __future__ import annotations

from replay.systems.hip_lift.physics import MODES, HipLiftBatch, HipLiftConfig, HipLiftRun, Policy
from replay.systems.hip_lift.therapist import SKILLS

__all__ = ["MODES", "SKILLS", "HipLiftBatch", "HipLiftConfig", "HipLiftRun", "Policy"]
