# Quantile tracking, the P term of conformal PID control (Angelopoulos, Candes & Tibshirani 2023):
# q_{t+1} = q_t + step * B_t * (err_t - alpha), B_t the largest score of the last `interval` frames.
kind: pid
step: 0.5           # eta, unitless (docs/CONFORMAL.md: chosen on validation blocks)
