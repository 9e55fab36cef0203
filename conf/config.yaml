# torchrl-mbae training configuration. The keys, their defaults, types and allowed values are the
# schema in torchrl_mbae/pipeline/config/schema.py; `python train.py --cfg job` prints the composed config.
# The groups below set what differs from the schema's defaults. The env group comes last so that an
# env file can set its own defaults for any section; command-line overrides win over everything.
defaults:
  - train_schema
  - _self_
  - algo: cacla
  - mbae: "on"
  - world_model: gan
  - logger: csv
  - env: particle
  # an env's settings for one learner, where conf/env_algo/<env>_<algo>.yaml exists
  - optional env_algo: ${env}_${algo}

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
