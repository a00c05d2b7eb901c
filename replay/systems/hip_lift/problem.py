"""The hip-lift problem (papers/therapist-taught-gmm-gmr-foot-drop.txt): patient state -> lift.

The policy sees the patient's state of the paper's ξ — ``[Δx_p, ẋ_p,u]``: the forward position of
the sound toe minus the affected toe's (m) and the sound toe's forward velocity (m/s), tracked at
100 Hz — and returns the robot end effector's lift-axis position ``x_r`` (m, the robot base frame;
absolute). One *update* is one gait cycle of the affected leg (a session: the paper's 10 cycles =
``converge_within + hold_updates``); there is no success band: the outcome is the toe clearance.

Signal ranges (per cycle): rope tension at most :data:`ROPE_FORCE_LIMIT_N`; robot lift-axis speed
at most :data:`ROBOT_SPEED_LIMIT_M_S`. The simulator adds its ``no_scuffing`` gate (minimum
mid-swing toe clearance of both feet above 0 in every swing).
"""

from __future__ import annotations

from gaitdata.problems.spec import Dim, ProblemSpec, SignalRange

__all__ = ["HIP_LIFT", "ROBOT_SPEED_LIMIT_M_S", "ROPE_FORCE_LIMIT_N"]

ROPE_FORCE_LIMIT_N = 150.0
"""Largest rope tension allowed in a cycle (N): ~20 % of a 75 kg patient's weight."""
ROBOT_SPEED_LIMIT_M_S = 1.0
"""Largest robot lift-axis speed allowed in a cycle (m/s)."""

HIP_LIFT = ProblemSpec(
    name="hip-lift",
    description="therapist-taught hip lift for foot drop: patient state [Δx_p, ẋ_p,u] -> robot "
    "lift x_r (GMR of demonstrations, TDE impedance robot)",
    paper="therapist-taught-gmm-gmr-foot-drop.txt",
    state=(
        Dim("delta_toe_x_m", "m", "mm", 1000.0, label="Δx_p (sound − affected toe)"),
        Dim("sound_toe_velocity_m_s", "m/s", label="ẋ_p,u (sound toe velocity)"),
    ),
    action=(Dim("robot_lift_m", "m", "mm", 1000.0, label="robot lift axis x_r"),),
    action_mode="absolute",
    converge_within=5,
    hold_updates=5,
    signal_ranges=(
        SignalRange("rope_force", "rope tension", "peak_rope_force_n", "N",
                    high=ROPE_FORCE_LIMIT_N),
        SignalRange("robot_speed", "robot lift-axis speed", "peak_robot_speed_m_s", "m/s",
                    high=ROBOT_SPEED_LIMIT_M_S),
    ),
)
