"""Gymnasium single-agent views of the game: ChaserEnv / EscapeeEnv (the other agent plays a fixed
policy) and ChaserVectorEnv.
"""
