"""learn: the paper's learner -- the shared Q/pi CNN, the replay of the latest tuples and the
Adam update of l_total = (l_A + l_a) / 2 (paper SIII-B, SIII-C "Parameters update").

Modules: ``learn.nets`` (``NetConfig``, ``QPiNet``, ``build_net``), ``learn.replay_buffer``
(``Transition``, ``Batch``, ``ReplayBuffer``) and ``learn.learner`` (``LearnerConfig``,
``Learner``). Import them directly; this package file imports nothing heavy (no torch).
"""
