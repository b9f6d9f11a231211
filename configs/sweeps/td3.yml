# The TD3 runs beside SAC's in the README's "A second algorithm family" (issue 14): TD3 with
# configs/td3.yml's SRR recipe (its n_timesteps), three training seeds, scored on the frozen
# held-out suite beside the references (those of the other sweeps, job for job). The traverse's
# TD3 runs are configs/sweeps/traverse-td3.yml's, apart: at 65 steps/s they did not fit beside
# the session's other sweeps, and kept apart, adding them reruns none of these.
#   rtg sweep configs/sweeps/td3.yml --out sweeps/td3
#   rtg report sweeps/baselines sweeps/traverse sweeps/sac sweeps/td3 --plot-dir docs/baselines
# A rerun skips what is done.
name: td3
algos: [td3]
seeds: [0, 1, 2]
variants:
  default: {}
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-test-v0]
    references: [cg, fixed]
