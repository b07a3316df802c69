# Deep evidential regression: a normal-inverse-gamma head; lam weighs the evidence regulariser (> 0).
_target_: bayesdrive.methods.Evidential
lam: 0.01
