"""The game's pure parts: geometry, keyword checks, rewards (Eq. 1), the episode's end rules,
scenarios, records, metrics, registries, atomic files. No simulator, no PettingZoo.
"""
