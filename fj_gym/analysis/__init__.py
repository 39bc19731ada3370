"""Studies of the model and the controller: modal analysis, robustness to model error,
the derivation of the PID scales."""
