# The exploring run of traverse-ledges.yml (bc_ledges_balance1_frozen_warm_ppo_g999_ledges_std1:
# PPO at gamma 0.999 on `ledges` after the balance-1 DFS clone of `ledges`, log std -1.0)
# trained 2.5 times longer (issue 14), five seeds, scored on traverse-test-v0:
#   rtg sweep configs/sweeps/traverse-ledges-long.yml --out sweeps/traverse-ledges-long
#   python scripts/traverse-targets.py sweeps/traverse-ledges-long --robustness
# Why: at 400,000 steps its EvalCallback's mean return was still rising on four seeds of five
# (seed 0: 3, 31, 43, 81 at 100k-400k), and the run that met the most targets (seed 3) was one
# of them. The collections are traverse-ledges.yml's (the same clone key); the learning rate
# still falls linearly to 0, now over 1,000,000 steps.
name: traverse-ledges-long
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_balance1_frozen_warm_ppo_g999_ledges_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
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
