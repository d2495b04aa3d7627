"""The episode engine: seats that play, recorders that keep, one loop for every protocol."""
