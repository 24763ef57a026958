"""Runs over datasets: `evaluation.evaluate` (presets x sequences), `sweep.sweep` (a grid of numbers in one
program), `baselines` (OpenCV trackers), and the engines that carry the jobs.

- `options`: the one frozen `RunOptions` of a run and the argument checks evaluate and sweep share.
- `tasks`: the job and task types every engine is given, the lane loop their workers share, CPU pinning.
- `engines`: the engine interface (`run(jobs, options, on_end, progress) -> stats`), the in-process
  engine and `engine_for(options, ...)`; `procs` (pinned worker processes) and `ray_engine` (a Ray
  cluster) implement it too, as `baselines.OpenCVEngine` does for OpenCV's trackers.
Results are written and scored by `jaxstaple.scoring`.
"""
