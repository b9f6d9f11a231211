# One-seed probes of the DFS clone fitted on absolute error (issue 14): agents/imitation.py's
# `loss: l1`, the traverse-imitation-balance sweep's recipes otherwise, on traverse-test-v0.
#   rtg sweep configs/sweeps/traverse-imitation-l1.yml --out sweeps/traverse-imitation-l1
#   python scripts/traverse-targets.py sweeps/traverse-imitation-l1
# Where DFS in like states holds full torque in some and brakes in others, squared error fits
# their mean, a torque neither drives; absolute error fits their (weighted) median, one of them.
#   bc_l1                 balance 0, 10 m of terrain ahead
#   bc_l1_balance05       balance 0.5
#   bc_l1_balance1        balance 1
#   bc_look40_l1          balance 0, 40 m ahead (lookahead_m)
#   bc_look40_l1_balance05  balance 0.5, 40 m ahead
#   bc_look40_l1_balance075 balance 0.75, 40 m ahead
#   bc_look40_l1_balance1   balance 1, 40 m ahead
name: traverse-imitation-l1
algos: [ppo]
seeds: [0]
variants:
  bc_l1: &bc
    learning_rate: 0.0
    n_timesteps: 4096
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg: &bc_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1}
  bc_l1_balance05:
    <<: *bc
    rtg:
      <<: *bc_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1, balance: 0.5}
  bc_l1_balance1:
    <<: *bc
    rtg:
      <<: *bc_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1, balance: 1.0}
  bc_look40_l1: &look40
    <<: *bc
    rtg: &look40_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1}
  bc_look40_l1_balance05:
    <<: *look40
    rtg:
      <<: *look40_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1, balance: 0.5}
  bc_look40_l1_balance075:
    <<: *look40
    rtg:
      <<: *look40_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1, balance: 0.75}
  bc_look40_l1_balance1:
    <<: *look40
    rtg:
      <<: *look40_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, loss: l1, balance: 1.0}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
