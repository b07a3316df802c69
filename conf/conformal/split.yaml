# Static split conformal: the validation scores' ceil((n+1)(1-alpha))-th smallest, fixed along the drive.
kind: split
