# PPO after the balanced DFS clone, with and without a critic warm-up (issue 14), five seeds,
# scored on traverse-test-v0:
#   rtg sweep configs/sweeps/traverse-imitation-warmup.yml --out sweeps/traverse-imitation-warmup
#   python scripts/traverse-targets.py sweeps/traverse-imitation-warmup --robustness
# The clone is the balance sweep's bc_balance1 (agents/imitation.py's `balance: 1`); PPO then
# goes on as the traverse-imitation sweep's bc_ppo (lin_1e-4, log std -1.5, on `features`):
#   bc_balance1_ppo        300,000 steps of PPO from the start
#   bc_balance1_warm_ppo   100,000 steps that update the critic alone (`critic_warmup`), then
#                          300,000 of PPO
#   bc_look40_balance1_warm_ppo   the same, 40 m of terrain ahead (lookahead_m)
#   bc_balance1_frozen_warm_ppo         bc_balance1_warm_ppo with the observation normalization
#                                       held as the clone was fitted (freeze_normalization)
#   bc_look40_balance1_frozen_warm_ppo  the same, 40 m ahead
name: traverse-imitation-warmup
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_balance1_ppo: &bc
    learning_rate: lin_1e-4
    n_timesteps: 300000
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg: &bc_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0}
  bc_balance1_warm_ppo:
    <<: *bc
    n_timesteps: 400000
    rtg:
      <<: *bc_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000}
  bc_look40_balance1_warm_ppo:
    <<: *bc
    n_timesteps: 400000
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000}
  bc_balance1_frozen_warm_ppo:
    <<: *bc
    n_timesteps: 400000
    rtg:
      <<: *bc_rtg
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
  bc_look40_balance1_frozen_warm_ppo:
    <<: *bc
    n_timesteps: 400000
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
