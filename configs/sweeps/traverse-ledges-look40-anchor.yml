# traverse-ledges-look40-long.yml's run (the exploring run on `ledges`, its balance-1 clone and
# 1,000,000 steps of PPO at gamma 0.999, with 40 m of terrain ahead) with the clone kept as an
# anchor (pretrain.anchor_steps: before each rollout past the critic's warm-up, that many
# minibatches of the clone's balanced regression on its 200,000 DFS states, at a learning rate
# falling from 1e-4 to 0 over the run) (issue 14), its collections traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-anchor.yml --out sweeps/traverse-ledges-look40-anchor
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-anchor --robustness
# Why: along the 2e6 run's learning curves the clone after the critic's warm-up crosses 96.7 %
# of the rough 0.3 profiles at 100,000 steps and PPO has traded that for speed and the library
# by 300,000 (50 %), winning it back slowly (83 % at 2e6): whether an anchor keeps the braking
# while PPO finds the rest. PPO itself takes 160 minibatch steps an update (10 epochs of 16).
# Result (README, "The clone as an anchor"): it keeps the braking (rough 0.3 90 and 93 %) and
# gives back hill_ditch (2 seeds of 5) and time (1.18 x DFS's): the same trade.
name: traverse-ledges-look40-anchor
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_anchor16_ppo_g999_ledges_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, anchor_steps: 16}
  bc_ledges_look40_balance1_frozen_warm_anchor64_ppo_g999_ledges_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, anchor_steps: 64}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
