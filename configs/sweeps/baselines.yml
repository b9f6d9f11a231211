# The SRR runs behind the README's "PPO against the references" tables, reported beside the
# traverse sweep's and the SAC sweep's as one:
#   rtg sweep configs/sweeps/baselines.yml --out sweeps/baselines
#   rtg sweep configs/sweeps/traverse.yml --out sweeps/traverse
#   rtg sweep configs/sweeps/sac.yml --out sweeps/sac
#   rtg report sweeps/baselines sweeps/traverse sweeps/sac --plot-dir docs/baselines
# PPO with configs/ppo.yml's SRR recipe (CG cloned), five training seeds, each run scored on the
# frozen held-out suite beside the references (scored once: they are deterministic). The
# traverse's PPO runs are the traverse sweep's (its two training distributions, five seeds each).
# A rerun skips what is done, so the sweep can run in parts.
name: baselines
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  default: {}
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-test-v0]
    references: [cg, fixed]
