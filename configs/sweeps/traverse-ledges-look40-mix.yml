# traverse-ledges-look40-long.yml's run (the exploring run on `ledges`, its balance-1 clone and
# 1,000,000 steps of PPO at gamma 0.999, with 40 m of terrain ahead) with PPO's profiles drawn
# half from `ledges` and half from plain `rough` ground (terrain: [ledges, rough]) (issue 14),
# five seeds. The clone is collected on `ledges` as before (pretrain.env_kwargs), so it is the
# same clone and the collections are traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-mix.yml --out sweeps/traverse-ledges-look40-mix
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-mix --robustness
# Why: the targets weigh the rough groups (0.3, 0.5, 0.7) as much as the library, and `ledges`
# gives plain rough ground 2 profiles in 10; the run crosses hill_ditch on every seed and 4 of
# the 6 rough 0.3 profiles. With half its profiles rough ground (6 in 10 with no feature, 2 a
# big ledge), whether PPO keeps the braking there and the jumps at the ledges.
name: traverse-ledges-look40-mix
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_ppo_g999_ledges_rough_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: [ledges, rough], difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, env_kwargs: {terrain: ledges}}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
