# Sweep of the adhesion potential for the bead chain and the two lattices (seed paper Figs. 4, 5).
# Run:   virtlab sweep studies/chain_omega.yaml --workers 4
# Report again without rerunning:  virtlab study-report reports/chain_omega
name: chain_omega
description: >
  Young's modulus, bulk modulus and failure against the adhesion potential omega, on the
  chain (uniaxial pull), the square lattice (biaxial pressure) and the hexagonal lattice.
protocol:                          # paths relative to this file; a list is a dimension (protocol_file)
  - ../protocols/bead_tension.yaml
  - ../protocols/square_pressure.yaml
  - ../protocols/hex_compression.yaml
set:                               # fixed overrides, every point
  load.points: 20
  output.shapes: 0
vary:
  omega: {geomspace: [1.1, 50, 80]}
combine: grid                      # grid | zip
store_curve: false
