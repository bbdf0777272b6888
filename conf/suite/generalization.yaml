# Generalization (paper section IV, fine-tuning figure): hard tasks in the out-of-distribution indoor
# environment, 5 scenes x 5 runs. Evaluate the zero-shot model and its fine-tuned copies together:
#   python eval.py suite=generalization checkpoints=[zero.ckpt,ft10.ckpt,ft20.ckpt,ft30.ckpt] minutes=[0,10,20,30]
# (minutes may be left out when the checkpoints' configs record finetune.minutes, as
# conf/experiment/finetune_indoor.yaml does); success vs minutes is plotted.
name: generalization
kind: closed_loop
runs: 5
curve: true
levels:
  indoor:
    scenes: {_target_: viden.sim.suites.indoor, seed: 0, n: 5}
published:
  viden: {label: ViDEN zero-shot (0 min), indoor: 55}
