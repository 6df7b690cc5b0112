# Scale-out on Kubernetes (not executed here: no cluster). Three steps over one shared volume (`raap-data`,
# ReadWriteMany: the pipeline file, its sources, the memory and the plan folder; the dataset may be s3://):
#   1. `raap-pipeline plan /data/nightly.toml --shards 8 --out /data/plans/$PLAN` (a plain Job, or by hand);
#   2. the Indexed Job below: pod i runs shard i (`JOB_COMPLETION_INDEX` → `--shard`), retried per index;
#   3. the commit Job, created once the Indexed Job is Complete (`kubectl wait --for=condition=complete`).
# Replace PLAN with the plan's folder name and set completions to the plan's shard count.
apiVersion: batch/v1
kind: Job
metadata:
  name: raap-shards-PLAN
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 4
  backoffLimitPerIndex: 3   # a shard is retried alone; a shard with a receipt does nothing when rerun
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: raap:latest
          command: ["sh", "-c", "exec raap-pipeline write-shard --plan /data/plans/PLAN/plan.json --shard $JOB_COMPLETION_INDEX"]
          resources: { requests: { cpu: "2", memory: 4Gi } }
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: raap-data } }]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: raap-commit-PLAN
spec:
  backoffLimit: 2   # commit is safe to run again; exit 75 (a shard without a receipt) fails it visibly
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: commit
          image: raap:latest
          command: ["raap-pipeline", "commit", "--plan", "/data/plans/PLAN/plan.json"]
          volumeMounts: [{ name: data, mountPath: /data }]
      volumes: [{ name: data, persistentVolumeClaim: { claimName: raap-data } }]
