# traverse-ledges-look40-mix.yml's run (PPO's profiles half `ledges`, half plain `rough`, after the
# balance-1 clone of DFS on `ledges`) with a price of time twice as high: time_weight 2.0, 2 of
# reward lost per second instead of 1 (issue 14), one seed (a probe: the price of 5 in
# traverse-ledges-look40-mix-time5.yml is the five-seed run), on traverse-ledges-look40's
# collections:
#   rtg sweep configs/sweeps/traverse-ledges-look40-mix-time2.yml --out sweeps/traverse-ledges-look40-mix-time2
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-mix-time2 --robustness
# Why: the mix crosses 60.5 % of the suite and rough 0.3 on 4 seeds of 5, but at 1.24 x DFS's
# time (the target is 1.10); on `ledges` alone the same run took 1.11. On one seed a price of
# 0.25 made the run slower (1.20 against 1.09 at 1.0), so whether a higher price buys the time
# back without giving the rough ground up. The suite's success and time do not depend on the
# reward, so the scores compare with the mix's.
name: traverse-ledges-look40-mix-time2
algos: [ppo]
seeds: [0]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_ledges_rough_tw2_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: [ledges, rough], difficulty: [0.0, 0.7], time_weight: 2.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: ledges, time_weight: 1.0}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
