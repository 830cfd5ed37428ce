# The tuner benchmark's full study (studies/benchmark_tuner.py: the five criteria over
# the tuner's default ranges, TPE, seed 0; 100 trials here, not 200) on the published
# model, as a file: the peer of studies/default_search_epigraph.yaml (issue 10 §1, whether
# the epigraph cot should be the default where a study's box is not cot-led):
#   gaittune tune studies/default_search.yaml --workers 2 --storage sqlite:///out/default.db
#   gaittune report --storage sqlite:///out/default.db --study default-search --out DIR
name: default-search
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d
mesh: 50
trials: 100
sampler: tpe
objective: r2
seed: 0
