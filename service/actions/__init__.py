"""Actions: the control step (observation in, setpoints out) with the serving-time safety layer."""
