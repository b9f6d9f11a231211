# traverse-ledges-look40.yml's run (the exploring run on `ledges`, its clone and PPO with 40 m
# of terrain ahead) with 1,000,000 steps of PPO instead of 400,000, as traverse-ledges-long.yml
# does for 10 m (issue 14), on five seeds, its collections traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-long.yml --out sweeps/traverse-ledges-look40-long
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-long --robustness
# Why: with 10 m ahead the longer run's seeds stopped splitting (rough 0.3 5 of 6 on four seeds,
# robustness on four) at the same time over DFS's; with 40 m ahead the 400,000-step run is within
# 1.10 x DFS's time but crosses fewer rough 0.3 profiles.
name: traverse-ledges-look40-long
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_ledges_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
