# Dynamically-tuned ACI (Gibbs & Candes 2022): ACI experts at each gamma of `steps`, exponentially weighted.
kind: dtaci
