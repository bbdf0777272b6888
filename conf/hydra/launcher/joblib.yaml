# Local parallel sweeps: python train.py -m hydra/launcher=joblib model=viden,viden_simplified seed=0,1
# (the plugin's own config, spelled out: this file shadows it under the same name).
_target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
n_jobs: 2                    # the laptop's cores; each job still uses torch's threads
backend: null
prefer: processes
require: null
verbose: 0
timeout: null
pre_dispatch: 2*n_jobs
batch_size: auto
temp_folder: null
max_nbytes: null
mmap_mode: r
