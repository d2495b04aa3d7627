"""Scripted multi-strategy demonstrators: labelled two-agent episodes to train and evaluate policies on."""
