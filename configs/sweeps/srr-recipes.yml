# The runs behind the README's "The SRR recipe" (issue 14): what each part of the recipe does.
#   rtg sweep configs/sweeps/srr-recipes.yml --out sweeps/srr-recipes
#   rtg report sweeps/srr-recipes --plot-dir docs/srr-recipes
#   python scripts/srr-targets.py sweeps/srr-recipes
#   python scripts/srr-learning-curves.py sweeps/srr-recipes --plot docs/srr-recipes/learning-curves.png
# Every run is scored on srr-test-v0 beside CG and the fixed pose. A rerun skips what is done.
#   bc_ppo     configs/ppo.yml's SRR entry as it stands: behaviour cloning of CG, then PPO
#   bc         behaviour cloning alone: the cloned policy, saved after one PPO rollout at
#              learning rate 0 (PPO's update then moves nothing)
#   ppo_delta  PPO alone on joint moves (no cloning), five times the steps, the default rate
#   ppo_target PPO alone on the env's own action (joint targets over their ranges): the
#              recipe the README shipped before
# The two ablations without cloning have three seeds each; the candidates five.
name: srr-recipes
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ppo: {}
  bc:
    learning_rate: 0.0
    n_timesteps: 2048
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-test-v0]
    references: [cg, fixed]
