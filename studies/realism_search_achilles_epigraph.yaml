# The compliant-Achilles search (studies/realism_search_achilles.yaml: same box, seed and
# start) with cot as an epigraph (metabolic_model: bhargava2004_epigraph); issue 10 §1,
# the epigraph on a second model:
#   gaittune tune studies/realism_search_achilles_epigraph.yaml --workers 2 \
#       --storage sqlite:///out/achilles_epigraph.db
#   gaittune report --storage sqlite:///out/achilles_epigraph.db \
#       --study achilles-search-epigraph --out DIR
name: achilles-search-epigraph
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d_achilles
metabolic_model: bhargava2004_epigraph
mesh: 50
trials: 100
sampler: tpe
objective: r2
seed: 11
ranges:
  muscle_activity: {low: 0.03, high: 0.5, log: true}
  head_stability: {low: 0.04, high: 0.6, log: true}
  impact: {low: 0.3, high: 5.0, log: true}
  knee_ligament: {low: 30.0, high: 300.0, log: true}
enqueue:
  - {muscle_activity: 0.162, head_stability: 0.134, impact: 1.086, knee_ligament: 95.77}
