# `ray up deploy/ray-up.yaml`: an on-premise cluster of machines you own (provider: local),
# each running the ctxtree image in Docker. Fill in the addresses; keep the token file out
# of version control (generate it with `ray get-auth-token --generate`).
cluster_name: ctxtree
provider:
  type: local
  head_ip: head.cluster.invalid   # placeholder: your head machine
  worker_ips: [worker-1.cluster.invalid, worker-2.cluster.invalid]
auth:
  ssh_user: ray
  # ssh_private_key: ~/.ssh/id_ed25519
docker:
  image: ctxtree:2.61.0           # deploy/Dockerfile; the tag is the Ray version
  container_name: ctxtree
  run_options: ["--env RAY_AUTH_MODE=token", "--env RAY_AUTH_TOKEN_PATH=/home/ray/.ray/auth_token",
                "--env OMP_NUM_THREADS=1"]
min_workers: 2
max_workers: 2
file_mounts:
  /home/ray/.ray/auth_token: ~/.ray/auth_token
head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --dashboard-host=127.0.0.1 --num-cpus=1 --autoscaling-config=~/ray_bootstrap_config.yaml
worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379
