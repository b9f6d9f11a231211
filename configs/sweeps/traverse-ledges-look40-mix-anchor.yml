# traverse-ledges-look40-mix.yml's run (PPO's profiles half `ledges`, half plain `rough`) with
# traverse-ledges-look40-anchor-early.yml's anchor: 64 minibatches of the clone's regression
# before each rollout until 500,000 steps, PPO alone after (issue 14), five seeds, on
# traverse-ledges-look40's collections:
#   rtg sweep configs/sweeps/traverse-ledges-look40-mix-anchor.yml --out sweeps/traverse-ledges-look40-mix-anchor
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-mix-anchor --robustness
# Why: on their first two seeds the mix crosses every rough 0.3 profile and misses rough 0.5
# (3-4 of 6 where DFS crosses 5); the early anchor crosses 4-5 of the rough 0.5 ones.
name: traverse-ledges-look40-mix-anchor
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_anchor64to500k_ppo_g999_ledges_rough_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: [ledges, rough], difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, anchor_steps: 64, anchor_until: 500000, env_kwargs: {terrain: ledges}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
