# Offline metrics on held-out demos: ADE / FDE (m) and mean heading error (deg) of the predicted vs the
# demonstrated trajectory. Demos: offline.path=<file.h5>, else the checkpoint's validation demos.
name: offline
kind: offline
