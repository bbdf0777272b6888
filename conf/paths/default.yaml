# Repo-relative by default (commands run from the repository root); each is overridable by environment.
root_dir: ${oc.env:VIDEN_ROOT,.}
data_dir: ${oc.env:VIDEN_DATA_DIR,${paths.root_dir}/data}
log_dir: ${oc.env:VIDEN_LOG_DIR,${paths.root_dir}/outputs}
# The run folder Hydra made for this job (checkpoints, logs, results land here).
output_dir: ${hydra:runtime.output_dir}
