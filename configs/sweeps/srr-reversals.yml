# The runs behind the README's "A task where sequence matters" (issue 14): PPO from scratch on
# SRRReconfig-v0's cross-slope reversals with the joints at a quarter of their rates, five
# training seeds, scored on the frozen suite srr-reversals-test-v0 beside CG and the fixed pose.
#   rtg sweep configs/sweeps/srr-reversals.yml --out sweeps/srr-reversals
#   rtg report sweeps/srr-reversals --plot-dir docs/srr-reversals
# The variant overrides configs/ppo.yml's SRR entry: no cloning (CG is what is to be beaten),
# PPO's own learning rate and exploration, 300,000 steps on the variant's terrain and rates.
name: srr-reversals
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  ppo_reversals:
    n_timesteps: 300000
    learning_rate: lin_3e-4
    policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
    rtg:
      pretrain: null
      env_kwargs: {reconfigure: both, terrain: reversals, shoulder_rate_deg_s: 1.5, arm_rate_deg_s: 3.0}
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-reversals-test-v0]
    references: [cg, fixed]
