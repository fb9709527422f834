"""MADDPG and MATD3 in torch: the learner, its replay buffer and the trainer that collects through
the package's rollouts (the single env, or the batched game for the kinematic chasers)."""
