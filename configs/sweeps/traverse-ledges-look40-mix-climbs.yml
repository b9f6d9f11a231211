# traverse-ledges-look40-mix.yml's run with the long climbs: PPO's profiles half
# `ledges_long_climbs` (climbs of 10-60 m instead of 10-30 m), half plain `rough` (issue 14),
# five seeds. The clone is collected on `ledges` as before, so the collections are
# traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-mix-climbs.yml --out sweeps/traverse-ledges-look40-mix-climbs
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-mix-climbs --robustness
# Why: the mix misses the 25 deg incline (50 m of grade, to the goal) on 4 seeds of 5; on
# `ledges_long_climbs` alone the run crossed 20 deg climbs of up to 60 m on seed 3, and lost
# rough ground as the runs on `ledges` did, which the mix's rough half gave back.
name: traverse-ledges-look40-mix-climbs
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_climbs60_rough_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: [ledges_long_climbs, rough], difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: ledges}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
