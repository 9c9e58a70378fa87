# Uniaxial pull of a periodic bead chain (seed paper Fig. 2a/d and Fig. 4).
name: bead_tension
description: >
  A periodic chain of identical adhering cells, each touching two neighbours, pulled along
  its axis from 20 % compression to the point where the contacts open (pull-off).
protocol: uniaxial_pull
lattice: chain
omega: [1.5, 2, 4, 8, 16, 32]
load:
  measure: strain
  start: -0.2
  stop: failure
  points: 200
solver: analytic
output:
  curve: true
  summary: true
  report: true
  figures: true
  shapes: 4
