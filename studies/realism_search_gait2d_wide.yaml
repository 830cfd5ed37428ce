# The achilles search's box (studies/realism_search_achilles.yaml) on the published model,
# rigid tendons (issue 11): the same box, seed and enqueued start, so that the two reports
# tell what the compliant tendons do from what the wider box does:
#   gaittune tune studies/realism_search_gait2d_wide.yaml --workers 2 \
#       --storage sqlite:///out/gait2d_wide_search.db
#   gaittune report --storage sqlite:///out/gait2d_wide_search.db --study gait2d-wide-search \
#       --out DIR
name: gait2d-wide-search
criteria: [cot, muscle_activity, head_stability, impact, knee_ligament]
model: gait2d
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
