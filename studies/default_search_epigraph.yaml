# studies/default_search.yaml (the tuner benchmark's full study, 100 trials of the five
# criteria over the tuner's default ranges, TPE, seed 0, on the published model) with cot
# as an epigraph (issue 10 §1: whether the epigraph should be the default, where a
# study's box is not cot-led):
#   gaittune tune studies/default_search_epigraph.yaml --workers 2 \
#       --storage sqlite:///out/default_epigraph.db
#   gaittune report --storage sqlite:///out/default_epigraph.db \
#       --study default-search-epigraph --out DIR
name: default-search-epigraph
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d
metabolic_model: bhargava2004_epigraph
mesh: 50
trials: 100
sampler: tpe
objective: r2
seed: 0
