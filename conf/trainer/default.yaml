_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
max_epochs: 6
accelerator: cpu
devices: 1
precision: auto   # bf16-mixed where the CPU/GPU has fast bf16, 16-mixed on V100-class GPUs, else 32-true
deterministic: true
log_every_n_steps: 10
num_sanity_val_steps: 0
check_val_every_n_epoch: 1
enable_model_summary: false
enable_progress_bar: true
