# traverse-ledges-look40-long.yml's run (the exploring run on `ledges`, its balance-1 clone and
# 1,000,000 steps of PPO at gamma 0.999, with 40 m of terrain ahead) with PPO trained on
# `ledges_long_climbs`, whose climbs run 10-60 m instead of 10-30 m (issue 14), five seeds. The
# clone is collected on `ledges` as before (pretrain.env_kwargs), so it is the same clone and
# the collections are traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-climbs.yml --out sweeps/traverse-ledges-look40-climbs
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-climbs --robustness
# Why: the 1e6 run rolls back on the 25 deg incline (50 m of grade) on four seeds of five and on
# the 20 deg one on three, holding half torque up it; seeds 2 and 4 cross 20 deg climbs of up to
# 45 m and roll back on those of 50 and 60 m (scripts/traverse-diagnose.py climbs).
name: traverse-ledges-look40-climbs
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_climbs60_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges_long_climbs, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: ledges}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
