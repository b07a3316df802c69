"""The MC core: the dropout family (`dropout`) and the T stochastic passes of a batch (`sampling`)."""
