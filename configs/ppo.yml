# PPO hyperparameters per environment id, in rl-baselines3-zoo's format
# (https://rl-baselines3-zoo.readthedocs.io/en/master/guide/config.html).
#
# `rtg train ENV_ID` reads this file with yaml.safe_load and never evaluates any of it: schedules
# are "lin_<initial value>", `normalize` is a bool or a mapping of VecNormalize arguments, and
# `policy_kwargs` is a mapping. The `default` entry fills in whatever an id leaves out; the ids
# repeat it through a YAML merge key so that the zoo's own train.py, which knows no `default`,
# reads the same values:
#
#   python -m rl_zoo3.train --algo ppo --env SRRReconfig-v0 --gym-packages rough_terrain_gym --conf-file configs/ppo.yml
#
# The zoo passes every key of an id's entry it does not know to the PPO constructor, and takes
# env_kwargs on its command line (--env-kwargs), so what only rtg needs lives in the top-level
# `rtg:` entry, keyed by id, where the zoo never looks:
#   env_kwargs       keyword arguments of gymnasium.make for training
#   eval_env_kwargs  those of the EvalCallback's held-out env (merged over env_kwargs)
#   eval_freq        steps between EvalCallback evaluations (over all envs)
#   eval_episodes    episodes per evaluation
#   checkpoint_freq  steps between checkpoints (over all envs)

default: &default
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: !!float 1e6
  normalize: true
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -0.5

SRRReconfig-v0:
  <<: *default
  n_timesteps: !!float 1e6
  gamma: 0.95

HighSpeedTraverse-v0:
  <<: *default
  n_timesteps: !!float 1.5e6
  n_steps: 512

rtg:
  default:
    eval_env_kwargs: {terrain_split: test}
    eval_freq: 50000
    eval_episodes: 10
    checkpoint_freq: 50000
  SRRReconfig-v0:
    env_kwargs: {reconfigure: both}
  HighSpeedTraverse-v0:
    # The held-out comparison's terrain (agents/compare.py): rough profiles that the DFS
    # planner can cross; the default reward's price of time.
    env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0}
    eval_freq: 100000
    eval_episodes: 20
    checkpoint_freq: 100000
