# The gait2d search (studies/realism_search_gait2d.yaml: same box, seed and start) with
# cot as an epigraph (metabolic_model: bhargava2004_epigraph); issue 10 §1, the tuner's
# solves where cot leads:
#   gaittune tune studies/realism_search_gait2d_epigraph.yaml --workers 2 \
#       --storage sqlite:///out/epigraph.db
#   gaittune report --storage sqlite:///out/epigraph.db --study gait2d-search-epigraph --out DIR
name: gait2d-search-epigraph
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d
metabolic_model: bhargava2004_epigraph
mesh: 50
trials: 100
sampler: tpe
objective: r2
seed: 11
ranges:
  muscle_activity: {low: 0.05, high: 0.5, log: true}
  head_stability: {low: 0.04, high: 0.4, log: true}
  impact: {low: 0.3, high: 3.0, log: true}
  knee_ligament: {low: 30.0, high: 300.0, log: true}
enqueue:
  - {muscle_activity: 0.162, head_stability: 0.134, impact: 1.086, knee_ligament: 95.77}
