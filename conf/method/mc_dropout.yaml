# MC dropout over the paper's point regressor (the default): MSE training, the T passes' moments.
_target_: bayesdrive.methods.MCDropout
