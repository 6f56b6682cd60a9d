"""Learners: pure-function RL agents (state in, new state and metrics out)."""
