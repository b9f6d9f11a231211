# TD3 hyperparameters per environment id, in rl-baselines3-zoo's format, as configs/ppo.yml
# and configs/sac.yml (see their comments). `rtg train ENV_ID --algo td3` trains from here.
# TD3 explores by Gaussian noise on the executed action (the zoo's noise_type and noise_std, in
# the policy's action units) and updates its actor every policy_delay critic steps.

default: &default
  policy: MlpPolicy
  n_envs: 1
  n_timesteps: !!float 1e5
  normalize: {norm_obs: true, norm_reward: false}
  learning_rate: !!float 1e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch: [64, 64]

SRRReconfig-v0:
  <<: *default
  gamma: 0.95
  env_wrapper: rough_terrain_gym.envs.srr.wrappers.JointDeltaAction

HighSpeedTraverse-v0:
  <<: *default

rtg:
  default:
    algo: td3
    eval_env_kwargs: {terrain_split: test}
    eval_freq: 20000
    eval_episodes: 10
    checkpoint_freq: 20000
  SRRReconfig-v0:
    env_kwargs: {reconfigure: both}
  HighSpeedTraverse-v0:
    env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0}
    eval_episodes: 20
