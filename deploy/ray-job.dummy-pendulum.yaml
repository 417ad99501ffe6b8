# KubeRay RayJob: runs Algorithm 1 for the paper's Dummy-Pendulum setting on its own cluster
# (same shape as ray-cluster.ctxtree.yaml) and tears the cluster down when it finishes.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: ctxtree-dummy-pendulum
spec:
  entrypoint: python -m ctxtree run jobs/dummy-pendulum.yaml --run-dir s3://ctxtree-runs/dummy-pendulum
  # runtimeEnvYAML: |             # optional: ship a newer checkout than the image's
  #   working_dir: "https://example.invalid/ctxtree.zip"
  #   py_modules: ["service/ctxtree"]
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  # Resubmitting the same entrypoint resumes the run (finished nodes are kept).
  backoffLimit: 2
  rayClusterSpec:
    rayVersion: "2.61.0"
    headGroupSpec:
      rayStartParams:
        num-cpus: "1"
        dashboard-host: "127.0.0.1"
      template:
        spec:
          containers:
            - name: ray-head
              image: ctxtree:2.61.0
              env:
                - {name: RAY_AUTH_MODE, value: token}
                - name: RAY_AUTH_TOKEN
                  valueFrom:
                    secretKeyRef: {name: ctxtree-ray-token, key: auth_token}
                - {name: OMP_NUM_THREADS, value: "1"}
              resources:
                requests: {cpu: "1", memory: 4Gi}
                limits: {cpu: "1", memory: 4Gi}
    workerGroupSpecs:
      - groupName: trials
        replicas: 2
        minReplicas: 1
        maxReplicas: 4
        rayStartParams:
          num-cpus: "4"
        template:
          spec:
            containers:
              - name: ray-worker
                image: ctxtree:2.61.0
                env:
                  - {name: RAY_AUTH_MODE, value: token}
                  - name: RAY_AUTH_TOKEN
                    valueFrom:
                      secretKeyRef: {name: ctxtree-ray-token, key: auth_token}
                  - {name: OMP_NUM_THREADS, value: "1"}
                resources:
                  requests: {cpu: "4", memory: 8Gi}
                  limits: {cpu: "4", memory: 8Gi}
