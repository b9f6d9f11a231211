# TD3 on the traverse (issue 14, "A second algorithm family"): configs/td3.yml's traverse recipe
# (the terrain and reward of configs/ppo.yml's, 100,000 steps as SAC's), three training seeds,
# scored on the frozen held-out suite beside DFS. Kept apart from configs/sweeps/td3.yml, the
# SRR's runs, so that adding it reruns none of those:
#   rtg sweep configs/sweeps/traverse-td3.yml --out sweeps/traverse-td3
#   rtg report sweeps/traverse-td3 --plot-dir docs/td3
# A rerun skips what is done.
name: traverse-td3
algos: [td3]
seeds: [0, 1, 2]
variants:
  default: {}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs, zero]
