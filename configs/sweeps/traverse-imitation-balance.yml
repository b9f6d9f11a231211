# The DFS clone with its regression's torques evened out (issue 14): agents/imitation.py's
# `balance`, the traverse-imitation sweep's `bc` otherwise, scored on traverse-test-v0.
#   rtg sweep configs/sweeps/traverse-imitation-balance.yml --out sweeps/traverse-imitation-balance
#   python scripts/traverse-targets.py sweeps/traverse sweeps/traverse-imitation-balance --robustness
# DFS holds full torque in most states; the braking before a jump is rare in the data, and plain
# mean squared error fits the common torque there. `balance` weighs each state by its torque
# bin's count (tenths of [-1, 1]) to the power -balance:
#   bc_balance05   balance 0.5
#   bc_balance1    balance 1: every torque bin weighs the same in all
#   bc_look40_balance1   balance 1, 40 m of terrain ahead (lookahead_m) instead of 10
#   bc_look40_balance075 balance 0.75, 40 m ahead
name: traverse-imitation-balance
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_balance05: &bc
    learning_rate: 0.0
    n_timesteps: 4096
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg: &bc_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 0.5}
  bc_balance1:
    <<: *bc
    rtg:
      <<: *bc_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0}
  bc_look40_balance1:
    <<: *bc
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0}
  bc_look40_balance075:
    <<: *bc
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 0.75}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: []
