# Distance-aware novelty scores (docs/NOVELTY.md), fitted after training on the training frames' features:
# Mahalanobis (Ledoit-Wolf), a Gaussian mixture density and the k-th nearest-neighbour distance, each of the
# pooled pre-activations of the five conv layers and the last hidden FC layer, combined over the layers.
# Schema, defaults and checks: bayesdrive.novelty.NoveltyConfig; override as novelty.layers=[conv1,fc4].
scores: [mahalanobis, gmm, knn]
