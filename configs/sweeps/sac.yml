# The runs behind the README's "A second algorithm family" (issue 14): SAC with configs/sac.yml's
# recipe per env (its n_timesteps), three training seeds each, scored on the env's frozen
# held-out suite beside the references (the references of configs/sweeps/baselines.yml).
#   rtg sweep configs/sweeps/sac.yml --out sweeps/sac
#   rtg report sweeps/sac --plot-dir docs/sac
# A rerun skips what is done.
name: sac
algos: [sac]
seeds: [0, 1, 2]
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
