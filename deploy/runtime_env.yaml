# Runtime environment for `ray job submit` to a cluster whose nodes run the ctxtree image
# (deploy/Dockerfile) or otherwise have ctxtree's dependencies installed:
#
#   ray job submit --address http://127.0.0.1:8265 --runtime-env deploy/runtime_env.yaml \
#     -- python -m ctxtree run jobs/dummy-pendulum.yaml --run-dir s3://bucket/runs/dummy-pendulum
#
# working_dir ships the job files; py_modules ships this checkout's ctxtree package to every
# node (overriding the image's copy), so a change to the code needs no new image.
# Dependencies are NOT installed here: carl-bench and or-gym must be installed with --no-deps
# (their metadata pins gymnasium<1.0 / gym<=0.19), which a runtime_env `pip` list cannot
# express per package; bake them into the image (deploy/Dockerfile) instead.
working_dir: "."
py_modules: ["service/ctxtree"]
excludes: [".venv", "runs", ".git", "bench/results", "**/__pycache__"]
env_vars:
  OMP_NUM_THREADS: "1"        # one torch thread per process (2-9x faster on small nodes)
  MKL_NUM_THREADS: "1"
  RAY_USAGE_STATS_ENABLED: "0"
  SDL_VIDEODRIVER: "dummy"    # CARL initialises pygame's display at import
  RAY_JOB_STOP_WAIT_TIME_S: "30"  # `ray job stop`: SIGTERM, then SIGKILL after this (Ray's
                                  # default 3 s is shorter than a clean stop's checkpoints)
