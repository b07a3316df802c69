# @package _global_
# Amini et al. 2017, what the paper fixes: spatial dropout after every layer with keep probabilities 0.9
# (conv) and 0.5 (FC), MSE on 1/R, T = 50 MC samples. The paper says only "stochastic gradient descent", so
# training uses the project's recipe (Adam, dropout curriculum, the data source's epochs), with which the
# network learns (docs/EXPERIMENTS.md); experiment=paper_literal trains with SGD from the first step.
defaults:
  - override /dropout: spatial

dropout:
  keep_prob:
    conv: 0.9
    fc: 0.5
mc:
  samples: 50
