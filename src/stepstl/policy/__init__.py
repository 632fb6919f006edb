"""Learned System 1 policies: demonstrations, behaviour cloning, the policy executor.

- :mod:`stepstl.policy.dataset` - the demonstration data set on disk (LeRobot-convention layout,
  plain ``.npz`` files; numpy only);
- :mod:`stepstl.policy.model` - a small ResNet over the front and wrist cameras plus the
  proprioceptive state (torch);
- :mod:`stepstl.policy.train` - seeded behaviour cloning with validation loss and checkpoints;
- :mod:`stepstl.policy.executor` - :class:`PolicyExecutor`, the runtime's ``Executor`` over a
  checkpoint, rendering its cameras from the live environment every step.

Importing this package loads nothing heavy; torch is imported by the model, training and
executor modules only.
"""
