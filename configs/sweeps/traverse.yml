# The runs behind the README's "The traverse recipe" (issue 14): PPO on HighSpeedTraverse-v0
# trained on two distributions, scored on the frozen suite traverse-test-v0 beside every reference.
#   rtg sweep configs/sweeps/traverse.yml --out sweeps/traverse
#   rtg report sweeps/traverse --plot-dir docs/traverse
# rough03:  the recipe before issue 14: random rough profiles at difficulty 0.3 only, spelled out
#           so that this sweep means the same whatever configs/ppo.yml's traverse entry becomes.
# features: the same PPO on `terrain: features` (rough ground with a big hill, take-off ramps, a
#           ledge and ditch or a climb at a random place; rough alone 40 % of the time) at a
#           difficulty drawn from [0, 0.7] each episode: the suite's kinds of ground, never its
#           profiles (its rough ones are test-split seeds, its library ones fixed shapes).
name: traverse
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  features:
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0}
  rough03:
    rtg:
      env_kwargs: {terrain: rough, difficulty: 0.3, time_weight: 1.0}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: [dfs, point_mass, speed_hold, full_throttle, zero]
