# The runs behind the README's "The SRR recipe" (issue 14): what each part of the recipe does.
#   rtg sweep configs/sweeps/srr-recipes.yml --out sweeps/srr-recipes
#   rtg report sweeps/srr-recipes --plot-dir docs/srr-recipes
#   rtg sweep configs/sweeps/srr-ablations.yml --out sweeps/srr-ablations
#   python scripts/srr-targets.py sweeps/srr-recipes sweeps/srr-ablations
#   python scripts/srr-learning-curves.py sweeps/srr-recipes sweeps/srr-ablations \
#       --plot docs/srr-recipes/learning-curves.png --json docs/srr-recipes/learning-curves.json
# Every run is scored on srr-test-v0 beside CG and the fixed pose. A rerun skips what is done.
#   bc         configs/ppo.yml's SRR entry: behaviour cloning of CG alone, saved after one PPO
#              rollout at learning rate 0 (PPO's update then moves nothing)
#   bc_ppo     the clone, then PPO at a low learning rate and little exploration noise
#   bc_ppo_frozen  bc_ppo with the observation normalization held as the clone was fitted on it
#              (pretrain.freeze_normalization; bc_ppo's VecNormalize goes on updating it)
# (Run when ppo.yml's entry was bc_ppo's, as the variant {} and bc as these overrides: the same
# configs, and so, training being deterministic, the same runs. bc and bc_ppo spell out the
# clone of CG itself since configs/ppo.yml's entry clones a reweighted CG: srr-reweighted.yml.)
# The ablations without cloning are srr-ablations.yml.
name: srr-recipes
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_ppo:
    learning_rate: lin_5e-5
    n_timesteps: 100000
    rtg:
      pretrain: {reference: cg, samples: 200000, epochs: 30, noise: 0.3}
  bc:
    learning_rate: 0.0
    n_timesteps: 2048
    rtg:
      pretrain: {reference: cg, samples: 200000, epochs: 30, noise: 0.3}
  bc_ppo_frozen:
    learning_rate: lin_5e-5
    n_timesteps: 100000
    rtg:
      pretrain: {reference: cg, samples: 200000, epochs: 30, noise: 0.3, freeze_normalization: true}
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-test-v0]
    references: [cg, fixed]
