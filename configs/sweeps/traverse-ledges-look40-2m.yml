# traverse-ledges-look40-long.yml's run (the exploring run on `ledges`, its balance-1 clone and
# PPO at gamma 0.999, with 40 m of terrain ahead) with 2,000,000 steps of PPO instead of
# 1,000,000 (issue 14), five seeds, its collections traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-2m.yml --out sweeps/traverse-ledges-look40-2m
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-2m --robustness
# Why: from 400,000 to 1,000,000 steps the same run crossed more rough profiles (0.3: 46.7 to
# 75 %, two seeds) for a little more time (1.08 to 1.12 x DFS's); whether the trend goes on.
name: traverse-ledges-look40-2m
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_ledges_std1_2m:
    learning_rate: lin_1e-4
    n_timesteps: 2000000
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
