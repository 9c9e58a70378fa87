# A bead chain of cells with physical units, for `virtlab compare` (see docs/studies.md).
# The numbers are illustrative, not measured: a 10 um cell, a membrane bending modulus of
# 2e-19 J (about 50 kT), a slab 5 um deep; omega comes from the adhesion energy,
# W R_cell^2 / k_b = 1e-8 * (1e-5)^2 / 2e-19 = 5.
name: tissue_chain
description: Uniaxial pull of a bead chain of 10 um cells, in SI units.
protocol: uniaxial_pull
lattice: chain
load:
  measure: strain
  start: -0.1
  stop: failure
  points: 100
solver: analytic
units:
  cell_radius: 10 um
  bending_rigidity: 2e-19 J
  slab_depth: 5 um
  adhesion_energy: 1e-8 J/m^2
