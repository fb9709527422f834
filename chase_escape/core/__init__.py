"""The game's pure parts: geometry, keyword checks, rewards, scenarios, records, metrics,
registries, atomic files. No simulator, no PettingZoo.
"""
