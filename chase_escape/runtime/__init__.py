"""Running episodes: the rollout loops (single env and batched), evaluation, episode tasks and the
executors that run them (serial, process pool, Ray), video.
"""
