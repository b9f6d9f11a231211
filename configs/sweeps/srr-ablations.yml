# The ablations of "The SRR recipe" without behaviour cloning, three seeds each (see
# srr-recipes.yml for the recipe's own runs):
#   rtg sweep configs/sweeps/srr-ablations.yml --out sweeps/srr-ablations
#   ppo_delta  PPO alone on joint moves, five times the recipe's steps, the default rate
#   ppo_target PPO alone on the env's own action (joint targets over their ranges): the
#              recipe the README shipped before
name: srr-ablations
algos: [ppo]
seeds: [0, 1, 2]
variants:
  ppo_delta:
    n_timesteps: 500000
    learning_rate: lin_3e-4
    policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
    rtg: {pretrain: null}
  ppo_target:
    n_timesteps: 500000
    learning_rate: lin_3e-4
    env_wrapper: null
    policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}
    rtg: {pretrain: null}
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-test-v0]
    references: [cg, fixed]
