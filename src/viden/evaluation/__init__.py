"""Evaluation: the paper's closed-loop protocols (section IV) in the simulator, offline metrics and reports.

Modules: ``reference`` (reference policies: straight, the reactive classical row, the privileged
planner), ``policies`` (load a runner per
checkpoint, model labels), ``suites`` (suite configs -> levels of scenes and seeded trials),
``closed_loop`` (one trial: runner + PD controller in ``NavEnv``; parallel workers), ``offline``
(ADE / FDE / heading error on held-out demos), ``report`` (results.json, results.md), ``plots``
(bars, fine-tuning curve, trajectories, GIFs) and ``run`` (``evaluate(cfg)``, behind ``eval.py``).
"""
