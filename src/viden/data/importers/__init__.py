"""Importers of real recordings (ROS bags, the ViDEN authors' dataset folders) into the demo file."""
