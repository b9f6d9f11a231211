# PPO after the DFS clones, with the observation normalization held, at a longer horizon
# (gamma 0.999 instead of 0.99), and PPO alone at that horizon (issue 14), five seeds, scored on
# traverse-test-v0:
#   rtg sweep configs/sweeps/traverse-imitation-long.yml --out sweeps/traverse-imitation-long
#   python scripts/traverse-targets.py sweeps/traverse-imitation-long --robustness
#   python scripts/traverse-learning-curves.py sweeps/traverse-imitation-long
# Why the horizon: at gamma 0.99 a state's value is about 100 steps (5 s) of progress, and going
# 11 m/s instead of 10 is worth a 3 % chance of a crash at once; at 0.999 the horizon is the
# whole episode (130-270 steps on the suite), a crash loses the rest of the profile's progress
# with the penalty, and the same speed is worth 0.9-1.6 % (python scripts/traverse-diagnose.py
# crash-price).
# The clones go on as traverse-imitation-warmup.yml's bc_balance1_frozen_warm_ppo: 200,000 DFS
# states on `features`, 100,000 steps that train the critic alone, the normalization held as the
# clone was fitted, then PPO at lin_1e-4, log std -1.5, on `features`:
#   bc_balance1_frozen_warm_ppo_g999        the balance-1 clone, 300,000 steps of PPO
#   bc_frozen_warm_ppo_g999                 the plain clone (balance 0), the same
#   bc_look40_balance075_frozen_warm_ppo_g999  the balance-0.75 clone with 40 m of terrain ahead
#   ppo_rough03_g999                        configs/ppo.yml's traverse PPO (rough03, no clone),
#                                           at gamma 0.999
#   bc_balance1_frozen_warm_ppo_g999_long   the first, 1,200,000 steps of PPO
#   bc_look40_balance1_frozen_warm_ppo_g999 the first with 40 m of terrain ahead
#   bc_balance1_frozen_warm_ppo_g995        the first at gamma 0.995, between the two
name: traverse-imitation-long
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_balance1_frozen_warm_ppo_g999: &clone
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
  bc_frozen_warm_ppo_g999:
    <<: *clone
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, critic_warmup: 100000,
         freeze_normalization: true}
  bc_look40_balance075_frozen_warm_ppo_g999:
    <<: *clone
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 0.75, critic_warmup: 100000,
         freeze_normalization: true}
  ppo_rough03_g999:
    gamma: 0.999
    rtg:
      env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0}
  bc_balance1_frozen_warm_ppo_g999_long:
    <<: *clone
    n_timesteps: 1300000
  bc_look40_balance1_frozen_warm_ppo_g999:
    <<: *clone
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
  bc_balance1_frozen_warm_ppo_g995:
    <<: *clone
    gamma: 0.995
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
