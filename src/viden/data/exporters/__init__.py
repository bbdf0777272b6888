"""Exporters of demo files into other projects' dataset layouts (LeRobotDataset v3.0, GNM / ViNT folders)."""
