# Parallel local jobs: `python train.py -m ... hydra/launcher=joblib` runs n_jobs jobs at once (-1: one per
# core) in loky worker processes. loky sets OMP_NUM_THREADS = cores // n_jobs in each worker, and train.py
# gives torch that many threads: one torch thread per job when every core runs a job, no oversubscription.
# Fewer jobs at once: hydra.launcher.n_jobs=2. Fields (and their check) are hydra-joblib-launcher's own.
_target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
n_jobs: -1
backend: loky
prefer: processes
require: null
verbose: 0
timeout: null
pre_dispatch: 2*n_jobs
batch_size: auto
temp_folder: null
max_nbytes: null
mmap_mode: r
