# Distance-aware novelty scores (docs/NOVELTY.md), fitted after training on the training frames' features:
# Mahalanobis (Ledoit-Wolf), a Gaussian mixture density and the k-th nearest-neighbour distance, each of the
# frame's own statistics and the pooled pre-activations of the five conv layers and the last hidden FC
# layer, read in both tails, combined by the maximum over the layers (all, `conditions`, `scenery`) and
# calibrated on out-of-fold training frames and the validation frames.
# Schema, defaults and checks: bayesdrive.novelty.NoveltyConfig; override as novelty.layers=[frame,conv1].
scores: [mahalanobis, gmm, knn]
