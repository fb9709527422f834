"""CMA-ES trainers (pycma): Algorithm 1 (LearnToChase against an ensemble grown by LearnToEscape)
and the hand-designed-environment baselines, with their config, presets and stage plan."""
