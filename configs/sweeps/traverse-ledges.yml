# PPO after the balance-1 DFS clone at gamma 0.999 (traverse-imitation-long.yml's
# bc_balance1_frozen_warm_ppo_g999), with PPO's own episodes on `ledges` instead of `features`
# (issue 14), five seeds, scored on traverse-test-v0:
#   rtg sweep configs/sweeps/traverse-ledges.yml --out sweeps/traverse-ledges
#   python scripts/traverse-targets.py sweeps/traverse-ledges --robustness
# Why: every run from the balance-1 clone that meets the rough and robustness targets misses
# hill_ditch on every seed, reaching its ledge slower than DFS. In `features` hill_ditch's ledge
# and ditch (5 m up, 6 m across, the far lip 1.5 m lower) is the corner of the ledges' ranges,
# and 1 ledge in 288 comes near it; in `ledges` four profiles in ten hold a ledge and ditch
# centred on those sizes.
#   bc_balance1_frozen_warm_ppo_g999_ledges     the clone as before, collected on `features`
#                                               (pretrain.env_kwargs: traverse-imitation-long's
#                                               collections), PPO on `ledges`
#   bc_ledges_balance1_frozen_warm_ppo_g999_ledges  the clone collected on `ledges` too: DFS
#                                               holds full torque toward a big ditch, where the
#                                               first one's PPO brakes as the ditch comes into view
#   bc_look40_balance1_frozen_warm_ppo_g999_ledges  the first with 40 m of terrain ahead
#   bc_ledges_balance075_frozen_warm_ppo_g999_ledges  the second at balance 0.75 (the same
#                                               collections): the balance-1 clone of `ledges`
#                                               climbs to a big ditch at 0.5-0.9 torque, not 1
#   bc_ledges_balance1_frozen_warm_ppo_g999_ledges_std1  the second exploring more: log std -1.0
#                                               instead of -1.5 (the same collections)
name: traverse-ledges
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_balance1_frozen_warm_ppo_g999_ledges:
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: features}}
  bc_ledges_balance1_frozen_warm_ppo_g999_ledges:
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
  bc_look40_balance1_frozen_warm_ppo_g999_ledges:
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: features}}
  bc_ledges_balance075_frozen_warm_ppo_g999_ledges:
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 0.75, critic_warmup: 100000,
         freeze_normalization: true}
  bc_ledges_balance1_frozen_warm_ppo_g999_ledges_std1:
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
