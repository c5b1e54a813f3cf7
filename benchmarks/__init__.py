"""Benchmarks of springwing-jax against the baselines a user would write, in the same process.

Run everything with `python -m benchmarks` (see `benchmarks/README.md`); `--quick` is a smoke run.
Workloads, one module each:

- `w1_paper_grid`: the paper's 1944-point experimental grid (dimensional series).
- `w2_efficiency_map`: a 1e5-point non-dimensional series efficiency map, with FLOPs per point.
- `w3_sweep_scaling`: the `springwing sweep` CLI from 1e2 to 1e6 points, throughput and peak RSS.
- `w4_gradients`: grad / jvp cost relative to the forward solve, compile time, CLI cold start.

Shared pieces: `_reference` (tight independent scipy reference), `_baselines` (scipy loop and
naive diffrax), `_compare` (speed and accuracy of every method on the same points), `_flops`
(XLA cost analysis corrected for loop trip counts), `_harness` (timing, machine, table rows).
"""
