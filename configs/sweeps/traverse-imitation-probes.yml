# One-seed probes behind the README's "Cloning the DFS plan" (issue 14): what each setting of the
# DFS clone changes, one training seed each, scored on traverse-test-v0. The README's figures
# for them were measured on `rtg train --config` runs of these same configs (the sweep writes
# configs/ppo.yml with a variant's overrides, and trains and scores as rtg train and
# agents.suites.run_suite do); this sweep reruns them all:
#   rtg sweep configs/sweeps/traverse-imitation-probes.yml --out sweeps/traverse-imitation-probes
#   python scripts/traverse-targets.py sweeps/traverse sweeps/traverse-imitation-probes
# Every clone is saved after one PPO rollout at learning rate 0 unless it says PPO.
#   bc60k          60,000 states of DFS on `features`, replanned every 20 steps, [64, 64]
#   bc60k_dagger2  the same, then two DAgger rounds of 60,000 states each (the clone drives)
#   bc60k_scan025  the same, the terrain sampled every 0.25 m (lookahead_spacing_m)
#   bc60k_look40   the same, 40 m of terrain ahead
#   bc60k_rough    the same, collected on rough profiles of difficulty [0.1, 0.7]
#   bc200k         200,000 states, [256, 256], 40 epochs: the traverse-imitation sweep's clone
#   bc200k_look40  the same, 40 m ahead
#   bc60k_ppo      bc60k, then 400,000 steps of PPO on `features` (lin_1e-4, log std -1.5)
#   bc60k_look40_ppo_rough03   bc60k_look40, then 1e6 steps of PPO on rough 0.3 (lin_1e-4, log std -1)
#   ppo_rough03_scan025        the rough03 recipe (no cloning) with the terrain every 0.25 m
# With `balance` (configs/sweeps/traverse-imitation-balance.yml's clones, bc200k otherwise):
#   bc200k_balance075          balance 0.75
#   bc200k_balance1_e100       balance 1, fitted for 100 epochs instead of 40
#   bc200k_balance1_ppo        balance 1, then 300,000 steps of PPO on `features` (bc_ppo's)
#   bc200k_look40_balance1     balance 1, 40 m of terrain ahead
#   bc200k_look40_balance075   balance 0.75, 40 m ahead
# With `critic_warmup` (agents/imitation.py): PPO's first 100,000 steps after the fit update its
# critic alone, then 300,000 steps of PPO (bc_ppo's settings) update both:
#   bc200k_balance1_warm_ppo         the balance 1 clone, 10 m ahead
#   bc200k_look40_balance1_warm_ppo  the balance 1 clone, 40 m ahead
#   bc200k_balance1_warm_ppo_tw05    bc200k_balance1_warm_ppo, PPO on time_weight 0.5 instead of 1
#                                    (the clone collected as before: pretrain.env_kwargs)
#   bc200k_balance1_warm_ppo_tw025   the same, time_weight 0.25
#   bc200k_balance1_warm_ppo_lr3e5   bc200k_balance1_warm_ppo at learning rate lin_3e-5
#   bc200k_balance1_lr0_400k         the balance 1 clone, then 400,000 steps of PPO at learning
#                                    rate 0: the observation normalization alone moves
#   bc200k_balance1_frozen_lr0_400k  the same with the normalization held (freeze_normalization)
#   bc200k_balance1_frozen_warm_ppo  bc200k_balance1_warm_ppo with the normalization held
name: traverse-imitation-probes
algos: [ppo]
seeds: [0]
variants:
  bc60k: &bc60k
    learning_rate: 0.0
    n_timesteps: 4096
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
    rtg: &bc60k_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 60000, epochs: 30, noise: 0.3, replan_every: 20}
  bc60k_dagger2:
    <<: *bc60k
    rtg:
      <<: *bc60k_rtg
      pretrain: {reference: dfs, samples: 60000, epochs: 30, noise: 0.3, replan_every: 20, dagger: 2}
  bc60k_scan025:
    <<: *bc60k
    rtg:
      <<: *bc60k_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_spacing_m: 0.25}
  bc60k_look40:
    <<: *bc60k
    rtg:
      <<: *bc60k_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
  bc60k_rough:
    <<: *bc60k
    rtg:
      <<: *bc60k_rtg
      env_kwargs: {terrain: rough, difficulty: [0.1, 0.7], time_weight: 1.0}
  bc200k: &bc200k
    <<: *bc60k
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg: &bc200k_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20}
  bc200k_look40:
    <<: *bc200k
    rtg:
      <<: *bc200k_rtg
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
  bc60k_ppo:
    <<: *bc60k
    learning_rate: lin_1e-4
    n_timesteps: 400000
  bc60k_look40_ppo_rough03:
    <<: *bc60k
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0, lookahead_m: 40}
      pretrain:
        reference: dfs
        samples: 60000
        epochs: 30
        noise: 0.3
        replan_every: 20
        env_kwargs: {terrain: features, difficulty: [0.0, 0.7]}
  ppo_rough03_scan025:
    rtg:
      env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0, lookahead_spacing_m: 0.25}
  bc200k_balance075:
    <<: *bc200k
    rtg:
      <<: *bc200k_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 0.75}
  bc200k_balance1_e100:
    <<: *bc200k
    rtg:
      <<: *bc200k_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 100, noise: 0.3, replan_every: 20, balance: 1.0}
  bc200k_balance1_ppo:
    <<: *bc200k
    learning_rate: lin_1e-4
    n_timesteps: 300000
    rtg:
      <<: *bc200k_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0}
  bc200k_look40_balance1:
    <<: *bc200k
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0}
  bc200k_look40_balance075:
    <<: *bc200k
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 0.75}
  bc200k_balance1_warm_ppo:
    <<: *bc200k
    learning_rate: lin_1e-4
    n_timesteps: 400000
    rtg:
      <<: *bc200k_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000}
  bc200k_look40_balance1_warm_ppo:
    <<: *bc200k
    learning_rate: lin_1e-4
    n_timesteps: 400000
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000}
  bc200k_balance1_warm_ppo_tw05:
    <<: *bc200k
    learning_rate: lin_1e-4
    n_timesteps: 400000
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 0.5}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         env_kwargs: {time_weight: 1.0}}
  bc200k_balance1_warm_ppo_tw025:
    <<: *bc200k
    learning_rate: lin_1e-4
    n_timesteps: 400000
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 0.25}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         env_kwargs: {time_weight: 1.0}}
  bc200k_balance1_warm_ppo_lr3e5:
    <<: *bc200k
    learning_rate: lin_3e-5
    n_timesteps: 400000
    rtg:
      <<: *bc200k_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000}
  bc200k_balance1_lr0_400k:
    <<: *bc200k
    n_timesteps: 400000
    rtg:
      <<: *bc200k_rtg
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0}
  bc200k_balance1_frozen_lr0_400k:
    <<: *bc200k
    n_timesteps: 400000
    rtg:
      <<: *bc200k_rtg
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0,
         freeze_normalization: true}
  bc200k_balance1_frozen_warm_ppo:
    <<: *bc200k
    learning_rate: lin_1e-4
    n_timesteps: 400000
    rtg:
      <<: *bc200k_rtg
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: []
