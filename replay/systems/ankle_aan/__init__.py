"""ankle-aan: the assist-as-needed ankle orthosis of papers/rl-aan-gait-training-adhdp.txt (ADHDP
tunes the deadband width d per stride).

Modules: problem, physics, simulator, env, protocol, record, report, demo (see
replay.systems). Importing this package imports nothing heavy.
"""

__all__: list[str] = []
