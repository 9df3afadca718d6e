"""Skeletal-particle control (the paper's contribution): target shapes, their Reeb graph, skeletal
particle placement, the Gaussian RBF density fit, and the keyframe / path motion of the skeletal
particles. The control force itself is the effect ``reference.effects.skeletal_control``."""
