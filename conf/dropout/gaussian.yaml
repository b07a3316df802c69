# Multiplicative N(1, (1-p)/p) noise per activation.
kind: gaussian
# keep_prob (conv 0.9, fc 0.5, the paper's) and warmup_steps (250) come from the schema,
# bayesdrive.config.DropoutConfig; override them as dropout.keep_prob.fc=0.7 etc.
