"""The learning core: the learner's hyper-parameters and their checks (``config``), the numpy
network (``network``), the neural Q-learner (``learner``), its replayed database (``replay``),
the weights file format (``checkpoint``), the learner presets (``presets``) and the
one-network-per-behavior learner built from the learner's public parts (``factored``). It
imports nothing else of the package: a behavior, a task or a user's own script builds on it
from above."""
