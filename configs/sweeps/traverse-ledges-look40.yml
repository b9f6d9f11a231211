# The exploring run of traverse-ledges.yml (bc_ledges_balance1_frozen_warm_ppo_g999_ledges_std1:
# PPO at gamma 0.999 on `ledges` after the balance-1 DFS clone of `ledges`, log std -1.0) with
# 40 m of terrain ahead, the clone collected with it (issue 14), five seeds, scored on
# traverse-test-v0:
#   rtg sweep configs/sweeps/traverse-ledges-look40.yml --out sweeps/traverse-ledges-look40
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40 --robustness
# Why: of traverse-ledges.yml's runs, the exploring one crossed every library profile DFS crosses
# on 4 seeds of 5 (hill_ditch too) at 1.21 x DFS's time, and 40 m ahead (cloned on `features`)
# was the fastest, 1.11 x DFS's with single_hill within 1.10 on 4 seeds; neither met the rough
# targets on most seeds. This is the two together, the clone made on `ledges` with 40 m ahead
# (new collections: the observation is longer).
name: traverse-ledges-look40
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_ledges_std1:
    learning_rate: lin_1e-4
    n_timesteps: 400000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
