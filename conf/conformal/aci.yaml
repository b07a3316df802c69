# Adaptive conformal inference (Gibbs & Candes 2021): alpha_{t+1} = alpha_t + step (alpha - err_t) on a
# pool of the pool_size most recent scores (validation first, then each frame's once its label arrives).
kind: aci
step: 0.02          # gamma (docs/CONFORMAL.md: chosen on validation blocks)
