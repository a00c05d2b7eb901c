"""knee-fsm: the powered knee prosthesis of papers/offline-policy-iteration-knee-prosthesis.txt
(4-phase FSM impedance control tuned by offline policy iteration).

Modules: problem, physics, simulator, env, protocol, record, report, demo (see
replay.systems). Importing this package imports nothing heavy.
"""

__all__: list[str] = []
