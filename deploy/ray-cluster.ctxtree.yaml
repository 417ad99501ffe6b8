# KubeRay RayCluster for ctxtree: one head, a group of CPU workers, token authentication on.
# Each tree node is one Tune trial needing 1 CPU, so a level with K nodes trains K at a time
# on K free CPUs. Image: deploy/Dockerfile, tagged with the Ray version (rayVersion below).
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: ctxtree
spec:
  rayVersion: "2.61.0"            # must equal the Ray inside the image
  # enableInTreeAutoscaling: true # optional: grow workers while a wide level is pending
  headGroupSpec:
    rayStartParams:
      num-cpus: "1"               # the driver and Tune's controller; trials go to workers
      dashboard-host: "127.0.0.1" # reach it with `kubectl port-forward`, never a Service
    template:
      spec:
        containers:
          - name: ray-head
            image: ctxtree:2.61.0
            env:
              - name: RAY_AUTH_MODE
                value: token
              - name: RAY_AUTH_TOKEN
                valueFrom:
                  secretKeyRef:   # kubectl create secret generic ctxtree-ray-token
                    name: ctxtree-ray-token   #   --from-literal=auth_token=$(openssl rand -hex 32)
                    key: auth_token
              - name: OMP_NUM_THREADS
                value: "1"
            resources:
              requests: {cpu: "1", memory: 4Gi}
              limits: {cpu: "1", memory: 4Gi}
            ports:
              - {containerPort: 6379, name: gcs-server}
              - {containerPort: 8265, name: dashboard}
            # volumeMounts:             # optional: a shared volume for local run dirs;
            #   - {name: runs, mountPath: /runs}   # otherwise use an s3:// or gs:// --run-dir
  workerGroupSpecs:
    - groupName: trials
      replicas: 2
      minReplicas: 1
      maxReplicas: 8
      rayStartParams:
        num-cpus: "4"             # 4 trials per worker (1 CPU each, one torch thread each)
      template:
        spec:
          containers:
            - name: ray-worker
              image: ctxtree:2.61.0
              env:
                - name: RAY_AUTH_MODE
                  value: token
                - name: RAY_AUTH_TOKEN
                  valueFrom:
                    secretKeyRef: {name: ctxtree-ray-token, key: auth_token}
                - name: OMP_NUM_THREADS
                  value: "1"
              resources:
                # ~1.5 GiB per trial (RLlib algorithm, env copies, checkpoints in flight)
                requests: {cpu: "4", memory: 8Gi}
                limits: {cpu: "4", memory: 8Gi}
