# configs/ppo.yml's SRR recipe (behaviour cloning of CG, kept after one PPO rollout at learning
# rate 0) with a reweighted teacher (issue 14): CG minimizing eq 12 with the shoulders'
# clearance weight K_5, K_6 lowered from 10 and the arm's raised from 1 (pretrain.reference_weights).
# The env's reward and the cg reference it is scored beside keep the rover's weights.
#   rtg sweep configs/sweeps/srr-reweighted.yml --out sweeps/srr-reweighted
#   python scripts/srr-targets.py sweeps/srr-reweighted --json > docs/srr-recipes/reweighted.json
# Why: a clone of CG ties CG's mean stability and loses the tie by a hair on one seed of five
# (bc's seed 3, 99.88 %). The weights were chosen on 60 training terrains (seeds 1000-1059,
# scripts/srr-teacher-weights.py), never the suite's: with K_5 = 8, arm 1.5 the teacher holds
# 3.3 % more mean margin than CG and moves its joints 27 % less, for 0.4 % of its return.
name: srr-reweighted
algos: [ppo]
seeds: [0, 1, 2, 3, 4]
variants:
  bc_teacher_s8_a15:
    learning_rate: 0.0
    n_timesteps: 2048
    rtg:
      pretrain: {reference: cg, samples: 200000, epochs: 30, noise: 0.3, reference_weights: {shoulder_weight: 8.0, arm_weight: 1.5}}
  bc_teacher_s9_a15:
    learning_rate: 0.0
    n_timesteps: 2048
    rtg:
      pretrain: {reference: cg, samples: 200000, epochs: 30, noise: 0.3, reference_weights: {shoulder_weight: 9.0, arm_weight: 1.5}}
cpus_per_job: 1
retries: 2
envs:
  SRRReconfig-v0:
    suites: [srr-test-v0]
    references: [cg, fixed]
