"""``gait simulate``, ``gait replay`` and ``gait demo``: the commands of the replay layer
(entry points of group ``gaitdata.commands``; :mod:`gaitdata.cli` finds them there)."""
