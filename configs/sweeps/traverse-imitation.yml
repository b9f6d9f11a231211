# Behaviour cloning of the DFS plan on HighSpeedTraverse-v0 (issue 14), scored on traverse-test-v0
# beside the references, as configs/sweeps/traverse.yml scores PPO without it.
#   rtg sweep configs/sweeps/traverse-imitation.yml --out sweeps/traverse-imitation
#   python scripts/traverse-targets.py sweeps/traverse sweeps/traverse-imitation --robustness
# Both variants clone DFS on the features distribution (traverse.yml's `features`): 200,000
# states of each training profile's DFS plan driven with noise on its torque (each env's noise
# scale drawn from [0, 0.3]), replanned from where the car is every 20 steps, fitted for 40 epochs
# into a [256, 256] policy (agents/imitation.py).
#   bc       the clone alone, saved after one PPO rollout at learning rate 0
#   bc_ppo   the clone, then 300,000 steps of PPO on the same distribution at a low learning
#            rate and little exploration noise: "with" cloning, against traverse.yml's `features`
#            ("without": the same PPO from a random policy, 1.5e6 steps)
#   bc_ppo_frozen  bc_ppo with the observation normalization held as the clone was fitted on it
#            (pretrain.freeze_normalization)
name: traverse-imitation
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc:
    learning_rate: 0.0
    n_timesteps: 4096
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20}
  bc_ppo:
    learning_rate: lin_1e-4
    n_timesteps: 300000
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20}
  bc_ppo_frozen:
    learning_rate: lin_1e-4
    n_timesteps: 300000
    policy_kwargs: {net_arch: [256, 256], log_std_init: -1.5}
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
      pretrain: {reference: dfs, samples: 200000, epochs: 40, noise: 0.3, replan_every: 20, freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: []
