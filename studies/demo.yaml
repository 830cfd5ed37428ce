# The main job of `make demo`: a small real study on the embedded default (SQLite).
# Three criteria, cost of transport fixed at 1, the two others searched relative to it
# (each normalised by its value in the cost-of-transport walk), scored by overall R²
# against the default normative set, at a coarse mesh.
name: demo
criteria: [cot, muscle_activity, head_stability]
mesh: 25
trials: 30
sampler: tpe
objective: r2
seed: 1
