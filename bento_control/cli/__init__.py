"""The bento command and its verbs (bento launch, session, evaluate, experiment, bag)."""
