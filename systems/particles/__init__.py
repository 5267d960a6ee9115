"""Particles: emitters, pools, forces, sources, emission, dynamics, aging, prewarm, wind, drag, collisions and the fused step."""
