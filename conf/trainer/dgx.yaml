# The paper's machine, an 8-GPU NVIDIA DGX-1: DDP over 8 V100s with fp16 autocast and loss scaling (V100s
# have no bf16 units; on an A100/H100 DGX use trainer.precision=bf16-mixed). data.batch_size stays per GPU:
# with the default 32 a step sees 256 frames, 8x the 1-GPU batch, so the linear scaling rule gives
# model.optimizer.lr = 0.001 x 8 = 0.008 for the default Adam (docs/DISTRIBUTED.md: warm-up and when to scale less).
defaults:
  - ddp
devices: 8
precision: 16-mixed
