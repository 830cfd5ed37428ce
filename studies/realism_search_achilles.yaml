# The five-criterion search on the model with compliant Achilles tendons (issue 11), in a
# box around hand 0 (README) widened where the cot walk of this model normalises
# differently (its impact value is 1.6 times the published model's, so impact reaches 5):
#   gaittune tune studies/realism_search_achilles.yaml --workers 2 \
#       --storage sqlite:///out/achilles_search.db
#   gaittune report --storage sqlite:///out/achilles_search.db --study achilles-search --out DIR
name: achilles-search
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d_achilles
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
