# torchrl-mbae training configuration. The keys, their defaults, types and allowed values are the
# schema in torchrl_mbae/pipeline/config/ (schema.py, learners.py); `python train.py --cfg job` prints
# the composed config and `python train.py --explain` each value with the file it comes from.
# Each group below sets what differs from the schema's defaults, in this order: the learner's own
# defaults, the env's keys (env.*, its budget and its evaluation), then a preset, the learner settings
# chosen for one env and one learner; command-line overrides win over everything.
defaults:
  - train_schema
  - _self_
  - algo: cacla
  - mbae: "on"
  - world_model: gan
  - logger: csv
  - env: particle
  # by default the env's own preset, conf/preset/<env>_default.yaml; preset=<name> chooses another
  # (conf/preset/), preset=none none
  - preset: ${env}_default

hydra:
  # at a sweep's end: sweep_summary.json and a table of every job's summary
  callbacks:
    sweep_summary:
      _target_: torchrl_mbae.pipeline.multirun.SweepSummary
  sweep:
    # -m: one directory per job, named after its overrides (e.g. mbae.enabled-False__seed-1), so that
    # running the same sweep again into the same hydra.sweep.dir skips the finished jobs and resumes
    # the unfinished ones (docs/guide.md, "Sweeps")
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${job_dir:${hydra.job.override_dirname}}
  job:
    config:
      override_dirname:
        # options that do not change what a job computes stay out of its directory name, and so does
        # the frame budget: running a sweep again with a larger one continues its jobs
        exclude_keys: [progress_bar, num_threads, device, resume, collector.total_frames]
