"""What every trainer shares: the algorithm contract and the run folder (lock, ``run.json``,
atomic checkpoints, metrics), the checkpoint format, the env fields of every config, the plots."""
