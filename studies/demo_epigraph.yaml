# The demo study (studies/demo.yaml: same criteria, box, seed) with cot as an epigraph
# (metabolic_model: bhargava2004_epigraph); issue 10 §1: the epigraph where cot need not
# lead (the box lets muscle_activity and head_stability weigh up to 100 times cot):
#   gaittune tune studies/demo_epigraph.yaml --workers 2 --storage sqlite:///out/demo_epigraph.db
name: demo-epigraph
criteria: [cot, muscle_activity, head_stability]
mesh: 25
metabolic_model: bhargava2004_epigraph
trials: 30
sampler: tpe
objective: r2
seed: 1
