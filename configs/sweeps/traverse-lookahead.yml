# A one-seed probe behind the README's "The traverse recipe" (issue 14): the features
# distribution of configs/sweeps/traverse.yml with 30 m of terrain in the observation instead of
# 10 (lookahead_m, which travels with the policy into the suite), scored on traverse-test-v0.
#   rtg sweep configs/sweeps/traverse-lookahead.yml --out sweeps/traverse-lookahead
# One seed, so it tells whether a longer look ahead changes what the policy crosses, not by how
# much across seeds. Its references are the traverse sweep's.
name: traverse-lookahead
algos: [ppo]
seeds: [0]
variants:
  features_lookahead30:
    rtg:
      env_kwargs: {terrain: features, difficulty: [0.0, 0.7], time_weight: 1.0, lookahead_m: 30}
cpus_per_job: 1
retries: 2
envs:
  HighSpeedTraverse-v0:
    suites: [traverse-test-v0]
    references: []
