# The tuner benchmark's full study (studies/benchmark_tuner.py: 200 trials of the five
# criteria, the tuner's default ranges, TPE, seed 0) on the model with compliant Achilles
# tendons (issue 11), to compare the two models over the whole default space rather than
# one box:
#   gaittune tune studies/realism_search_achilles_default.yaml --workers 2 \
#       --storage sqlite:///out/achilles_default.db
#   gaittune report --storage sqlite:///out/achilles_default.db --study achilles-default \
#       --out DIR
name: achilles-default
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d_achilles
mesh: 50
trials: 200
sampler: tpe
objective: r2
seed: 0
