"""Pass/fail limits shared by several tests, each with the measurement it is derived from."""

DP_GRID_GAP_PCT = 0.5
"""How far (percentage points of "% of DP") a policy may beat DP. DP is optimal on its own grid;
replayed through the simulator it keeps the SoC grid's interpolation error, and a policy on the
same power grid (ECMS at 4 kW) can only win by that error. Derivation, DP on ECE15 at 4 kW,
SoC-corrected L/100 km by ΔSoC (2026-12-22, /tmp script of the issue-25 report):
0.004 → 3.1952, 0.002 → 3.1589, 0.001 → 3.1293, 0.0005 → 3.1267. The error falls about
linearly with ΔSoC until 0.001, then the halving changes the figure by 0.08 % (NEDC 0.12 %,
HWFET 0.02 %, docs/baselines.md "Grid convergence"), so at ΔSoC 0.001 DP is within ~0.1 % of its
grid-converged value; 0.5 points is 4× the largest of those changes. Measured against it on ECE15
(ΔSoC 0.001, 4 kW): ECMS 99.72 % / 100.29 % (SoC-corrected / same final SoC), rule 98.02 % /
99.10 %. At ΔSoC 0.005 the gap was 4 points (ECMS 104.0 %): the limit holds only on a grid of
0.001 or finer."""
