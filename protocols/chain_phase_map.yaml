# Where the chain's three phases sit over (v, omega) (seed paper Sec. IV.C).
name: phases_chain_map
description: >
  The staircase / D2 / zig-zag structure of the periodic bead chain (two cells per period) on a grid of
  reduced volumes and adhesion potentials, with the width of the D2 window and the barrier.
protocol: chain_phase_map
omega: [3, 4, 6, 8]
reduced_volume: [0.6, 0.7, 0.8, 0.85]
resolutions: [17]
