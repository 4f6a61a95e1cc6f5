"""Baselines beside the paper's method: PPO (gymnasium, stable-baselines3 imported here only)."""
