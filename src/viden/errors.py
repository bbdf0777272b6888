"""The error of a run's own configuration: a value that the entry points (``train.py``, ``eval.py``, ``deploy.py``,
``deploy.py replay``) or the runner settings refuse.

Files from elsewhere have error classes of their own, beside what reads them (``DemoFileError``,
``CheckpointError``, ``SceneError``, ``SuiteError``, ``ArtifactError``, ...); this one is for what the user typed:
a command-line override or a value of ``conf/``. The entry points print it, like those, in one line and exit
with code 2 (``viden.apps``).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A value of the run's configuration is refused; the message names the key, the value and what was expected."""
