"""Studies with people (and rehearsals with the simulated user): protocol files, subjects,
per-subject EMG calibration, trials run from an experimenter's console (docs/study.md)."""
