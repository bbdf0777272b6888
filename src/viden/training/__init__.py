"""Lightning training of the policies: ``PolicyModule``, schedules, metrics, plots and ``train(cfg)``.

Evaluation and deployment never import this package (they load checkpoints with ``viden.models.io``).
"""
