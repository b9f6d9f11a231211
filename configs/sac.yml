# SAC hyperparameters per environment id, in rl-baselines3-zoo's format, as configs/ppo.yml
# (see its comment for how rtg reads the file and what the `rtg:` entry holds). `rtg train ENV_ID
# --algo sac` trains from here; `algo: sac` in the `rtg:` entry says which algorithm the file is
# for (a file without it is PPO's). The zoo reads this file with `--algo sac`.
#
# Small networks and 100,000 steps: on this project's 2-core machine SAC makes one gradient
# step per env step at about 180 steps a second with [64, 64] (50 with the zoo's [256, 256]),
# so a run takes some 10 minutes on one core. The issue-14 sweep configs/sweeps/sac.yml trains
# these over 3 seeds beside the references; the README's "A second algorithm family" reports it.

default: &default
  policy: MlpPolicy
  n_envs: 1
  n_timesteps: !!float 1e5
  normalize: {norm_obs: true, norm_reward: false}
  learning_rate: !!float 3e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -3.0

SRRReconfig-v0:
  <<: *default
  gamma: 0.95
  # The policy moves the joints (fractions of their rate steps), as in configs/ppo.yml.
  env_wrapper: rough_terrain_gym.envs.srr.wrappers.JointDeltaAction

HighSpeedTraverse-v0:
  <<: *default

rtg:
  default:
    algo: sac
    eval_env_kwargs: {terrain_split: test}
    eval_freq: 20000
    eval_episodes: 10
    checkpoint_freq: 20000
  SRRReconfig-v0:
    env_kwargs: {reconfigure: both}
  HighSpeedTraverse-v0:
    # The terrain and reward of configs/ppo.yml's traverse recipe.
    env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0}
    eval_episodes: 20
