"""The built-in simulator: scenes as data, a 2.5-D world of vertical extrusions, a fast depth camera,
robot embodiments with a PD trajectory tracker, a privileged planner, the paper's test suites and a
gymnasium environment. Modules: ``scene``, ``shapes``, ``world``, ``camera``, ``robots``, ``controller``,
``planning``, ``suites``, ``env``, ``render``.
"""
