"""``gait fit`` and ``gait bo``: the commands of the learners layer (registered as entry points
of group ``gaitdata.commands``; :mod:`gaitdata.cli` finds them there)."""
