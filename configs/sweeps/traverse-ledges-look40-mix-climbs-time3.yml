# traverse-ledges-look40-mix-climbs.yml's run (PPO's profiles half `ledges_long_climbs`, half
# plain `rough`, after the balance-1 clone of DFS on `ledges`) at a price of time of 3 instead of 1
# (issue 14), three seeds (a probe), on traverse-ledges-look40's collections (the clone collected
# at the price of 1, as before):
#   rtg sweep configs/sweeps/traverse-ledges-look40-mix-climbs-time3.yml --out sweeps/traverse-ledges-look40-mix-climbs-time3
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-mix-climbs-time3 --robustness
# Why: with the long climbs the mix crosses the 25 deg incline on three seeds and holds every
# robustness case on every seed, at 1.22 x DFS's time; at a price of 5 the plain mix meets the
# time target on three seeds but gives up rough 0.3 on every seed. Between the two.
name: traverse-ledges-look40-mix-climbs-time3
algos: [ppo]
seeds: [0, 1, 2]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_climbs60_rough_tw3_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: [ledges_long_climbs, rough], difficulty: [0.0, 0.7], time_weight: 3.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: ledges, time_weight: 1.0}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
