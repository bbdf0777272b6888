# The rerun viewer (viden.viewer): eval.py logs every closed-loop trial, deploy.py replay every frame of its bag.
# Off unless chosen: viewer=rerun. What a recording holds: docs/evaluation.md#the-rerun-viewer
save: null      # a .rrd file to write (open it later with `rerun <file>`); null: spawn a viewer and stream to it
depth: true     # log the depth frames (about 14 kB a frame at 96x96; false: plans and poses only)
