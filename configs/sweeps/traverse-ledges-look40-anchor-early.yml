# traverse-ledges-look40-anchor.yml's anchor of 64 minibatches, ended at 500,000 steps
# (pretrain.anchor_until; its learning rate falls from 1e-4 to 0 over them), PPO alone for the
# run's second half (issue 14), five seeds, its collections traverse-ledges-look40's:
#   rtg sweep configs/sweeps/traverse-ledges-look40-anchor-early.yml --out sweeps/traverse-ledges-look40-anchor-early
#   python scripts/traverse-targets.py sweeps/traverse-ledges-look40-anchor-early --robustness
# Why: the anchor through the whole run keeps the clone's braking on rough ground (rough 0.3
# 93 %, every robustness case on every seed) and holds back what PPO alone finds (hill_ditch,
# time). PPO without an anchor trades the braking away in its first few hundred thousand steps,
# at its highest learning rate: whether an anchor through those, then none, keeps the one and
# finds the other.
name: traverse-ledges-look40-anchor-early
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ledges_look40_balance1_frozen_warm_anchor64to500k_ppo_g999_ledges_std1_1m:
    learning_rate: lin_1e-4
    n_timesteps: 1000000
    gamma: 0.999
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
    rtg:
      env_kwargs: {terrain: ledges, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 40}
      pretrain:
        {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, balance: 1.0, critic_warmup: 100000,
         freeze_normalization: true, anchor_steps: 64, anchor_until: 500000}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs]
