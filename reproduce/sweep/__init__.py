"""The sweep engine: jobs and their state on disk, the local process pool, SLURM, the dry-run projection."""
