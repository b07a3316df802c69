# Multiplicative N(1, (1-p)/p) noise per (sample, channel) on conv maps; per activation on FC.
kind: gaussian_spatial
# keep_prob (conv 0.9, fc 0.5, the paper's) and warmup_steps (250) come from the schema,
# bayesdrive.config.DropoutConfig; override them as dropout.keep_prob.fc=0.7 etc.
