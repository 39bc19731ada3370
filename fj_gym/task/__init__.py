"""The tuning task: scenarios, their fixed sets of draws, scored episodes, metrics and
the cost J, and the reference points."""
