"""Stable-Baselines3's PPO and SAC as chaser trainers, through the single-agent view."""
