"""Runs over datasets: `evaluation.evaluate` (presets x sequences), `sweep.sweep` (a grid of numbers in one
program), `baselines` (OpenCV trackers), and the engines that carry the jobs; `track` (one target through a
video or a folder of frames, into files).

- `options`: the one frozen `RunOptions` of a run, checked when made, and the argument checks evaluate
  and sweep share; `summary`: the `RunSummary` both return.
- `compilation_cache`: JAX's persistent compilation cache for a command's runs.
- `tasks`: the job and task types every engine is given, the lane loop their workers share, CPU pinning.
- `engines`: the engine interface (`run(jobs, options, on_end, progress) -> stats`), the in-process
  engine and `engine_for(options, ...)`; `procs` (pinned worker processes) and `ray_engine` (a Ray
  cluster) implement it too, as `baselines.OpenCVEngine` does for OpenCV's trackers.
Results are written and scored by `jaxstaple.scoring`.
"""
