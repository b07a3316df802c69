# A K-component Gaussian mixture head (the paper's future work), mixture NLL, MC dropout over its
# parameters; a frame is multimodal where >= 2 components hold at least `threshold` of the mean weight.
_target_: bayesdrive.methods.Mixture
components: 3
threshold: 0.2
beta: 0.0        # > 0: beta-NLL, each frame weighted by its detached mixture variance^beta
