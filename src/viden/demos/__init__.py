"""Demonstrations: the demonstrator walking a camera, detectors, box + depth -> target s_t, synthesis."""
