"""The demo file: the one format that recordings, importers and the simulator write and training reads.

``demo`` (one demonstration in memory, :class:`~viden.demofile.demo.Demo`), ``layout`` (the table of groups,
datasets and attributes the reader checks; ``viden info --schema`` prints it) and ``file`` (the HDF5 reader
and the atomic writer: :class:`~viden.demofile.file.DemoFile`, :class:`~viden.demofile.file.DemoWriter`).
It sits below the simulator's demonstrations (``viden.demos``) and the training data (``viden.data``), which
both read and write it; see docs/design.md#demo-file.
"""
