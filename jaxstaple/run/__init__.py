"""Runs over datasets: `evaluation.evaluate` (presets x sequences), `sweep.sweep` (a grid of numbers in one
program), `baselines` (OpenCV trackers), and the engines that carry the jobs (`engines`: in this
process, `procs`: worker processes, `ray_engine`: a Ray cluster). Results are written and scored by
`jaxstaple.scoring`.
"""
