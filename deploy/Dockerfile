# ctxtree image for Ray clusters (KubeRay, `ray up`): Ray's own image plus ctxtree.
# Build from the repository root:  docker build -f deploy/Dockerfile -t ctxtree:2.61.0 .
# The tag is the Ray version: KubeRay's rayVersion must match the Ray inside the image.
FROM rayproject/ray:2.61.0-py311-cpu

WORKDIR /home/ray/ctxtree
COPY --chown=ray:users pyproject.toml README.md ./
COPY --chown=ray:users service ./service
COPY --chown=ray:users jobs ./jobs

# 1. torch, CPU build, pinned (a bare `torch` would pull a multi-GB CUDA build).
RUN pip install --no-cache-dir torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
# 2. carl-bench and or-gym without their wrong pins (gymnasium<1.0, gym<=0.19); their real
#    runtime needs come with ctxtree's own dependencies in step 3.
RUN pip install --no-cache-dir --no-deps carl-bench==1.1.1 or-gym==0.5.0
# 3. ctxtree and the rest (Ray is already in the base image at the same version).
RUN pip install --no-cache-dir -e .

ENV OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 RAY_USAGE_STATS_ENABLED=0 SDL_VIDEODRIVER=dummy
