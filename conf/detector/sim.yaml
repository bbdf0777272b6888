# The simulator's person detector (viden.sim.detector.DetectorParams): the one detector that labels the
# synthesized demonstrations (train.py data=sim: data.synth.detector) and drives the closed loop (eval.py).
# docs/evaluation.md#the-detector states the rule. Changing a value re-synthesizes cached data=sim files.
max_range: 8.0       # m, to the person's centre
miss_prob: 0.07      # per frame
jitter_px: 1.0       # box-corner noise (std, pixels at 96 px width)
min_in_view: 0.4     # least share of the box's width inside the image
min_visible: 0.5     # least share of the 9 sight lines to the upper body free of obstacles
upper_body: 0.55     # the upper body starts at this share of the height (head and shoulders)
