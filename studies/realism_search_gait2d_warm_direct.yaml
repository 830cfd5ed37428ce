# The gait2d search (studies/realism_search_gait2d.yaml: same box, seed and start), with
# warm trials solved straight to the polish tolerance (budget.warm_to_polish) instead of
# converging at 1e-4 and being polished; issue 10 §1 (warm solves in the tuner):
#   gaittune tune studies/realism_search_gait2d_warm_direct.yaml --workers 2 \
#       --storage sqlite:///out/warm_direct.db
#   gaittune report --storage sqlite:///out/warm_direct.db --study gait2d-search-warm-direct --out DIR
# Compare its report's solve statistics with studies/results/realism_search_gait2d_warm_polished/
# (studies/realism_search_gait2d.yaml run at the same commit).
name: gait2d-search-warm-direct
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d
mesh: 50
trials: 100
sampler: tpe
objective: r2
seed: 11
budget: {warm_to_polish: true}
ranges:
  muscle_activity: {low: 0.05, high: 0.5, log: true}
  head_stability: {low: 0.04, high: 0.4, log: true}
  impact: {low: 0.3, high: 3.0, log: true}
  knee_ligament: {low: 30.0, high: 300.0, log: true}
enqueue:
  - {muscle_activity: 0.162, head_stability: 0.134, impact: 1.086, knee_ligament: 95.77}
