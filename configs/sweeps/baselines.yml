# The runs behind the README's "PPO against the references" tables:
#   rtg sweep configs/sweeps/baselines.yml --out sweeps/baselines
#   rtg report sweeps/baselines --plot-dir docs/baselines
# PPO with configs/ppo.yml's recipe per env (its n_timesteps), five training seeds each, every
# run scored on the env's frozen held-out suite beside the references (scored once: they are
# deterministic). A rerun skips what is done, so the sweep can run in parts.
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
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs, point_mass, speed_hold, full_throttle, zero]
