# traverse-ledges-look40-mix.yml's run (PPO's profiles half `ledges`, half plain `rough`, after the
# balance-1 clone of DFS on `ledges`) with the price of time five times as high: time_weight
# 5.0, 5 of reward lost per second instead of 1 (issue 14), five seeds, on
# traverse-ledges-look40's collections (the clone is collected at the price of 1, as before):
#   rtg sweep configs/sweeps/traverse-ledges-look40-mix-time5.yml --out sweeps/traverse-ledges-look40-mix-time5
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-mix-time5 --robustness
# Why: the mix crosses 60.5 % of the suite and rough 0.3 on 4 seeds of 5, but at 1.24 x DFS's
# time (the target is 1.10). At a price of 1 a run that is 10 % faster over a 9 s crossing
# gains 0.9 of reward, against 150 lost to a failure (the penalty of 100 and the bonus of 50
# not paid): braking is worth it if it saves one crossing in 170. At 5 the break-even is one in
# 33. A price of 2 (traverse-ledges-look40-mix-time2.yml, seed 0) was not faster. The suite's
# success and time do not depend on the reward, so the scores compare with the mix's.
name: traverse-ledges-look40-mix-time5
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_ledges_rough_tw5_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: [ledges, rough], difficulty: [0.0, 0.7], time_weight: 5.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: ledges, time_weight: 1.0}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
