"""The game (rules and episode bookkeeping, no PettingZoo), the batched kinematic game, the
observation bounds, the PettingZoo env and its renderer.
"""
