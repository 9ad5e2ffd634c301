# A tangle dataset as a Kubernetes Indexed Job: one shard per pod index, all pods writing into
# one ReadWriteMany volume (DESIGN §11). Edit image, COUNT, SHARDS (= completions) and the
# claim, then:
#   kubectl apply -f tools/cluster/k8s_dataset.yaml   # the shards + a suspended merge template
#   kubectl wait --for=condition=complete --timeout=24h job/tangle-dataset   # (*)
#   kubectl create job tangle-dataset-merge --from=cronjob/tangle-dataset-merge
# (*) never returns for a Job that failed (backoffLimit spent): the merge names the missing
# scenes and shards either way, so run it once the Job is complete or failed.
# Pod i runs `tangle dataset SPEC --count COUNT -o /data/DATASET --shard i/SHARDS --outputs
# OUTPUTS` (all, none or a list of ply,pcd,png,glb; docs/cluster.md). A retried
# or evicted pod resumes its shard (complete scenes are skipped, SIGTERM finishes the scene in
# flight within terminationGracePeriodSeconds). The merge is idempotent: run it again any time.
apiVersion: batch/v1
kind: Job
metadata:
  name: tangle-dataset
spec:
  completionMode: Indexed
  completions: 16          # SHARDS
  parallelism: 16
  backoffLimit: 48
  template:
    spec:
      restartPolicy: OnFailure
      terminationGracePeriodSeconds: 120
      containers:
        - name: tangle
          image: registry.example.com/tangle:latest
          env:
            - name: SPEC
              value: paper_bin_10
            - name: COUNT
              value: "10000"
            - name: SHARDS
              value: "16"
            - name: OUTPUTS
              value: all
            - name: OUT
              value: /data/paper_bin_10
          command: ["/bin/sh", "-c"]
          args:
            - exec tangle dataset "$SPEC" --count "$COUNT" -o "$OUT"
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --threads 2 --outputs "$OUTPUTS"
          resources:
            requests: { cpu: "2", memory: 3Gi }
            limits: { memory: 4Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: tangle-data   # ReadWriteMany (NFS, CephFS, EFS, ...)
---
# The merge step, kept suspended as a CronJob template so it runs only when created from it
# (kubectl create job ... --from=cronjob/tangle-dataset-merge) after the shards completed.
apiVersion: batch/v1
kind: CronJob
metadata:
  name: tangle-dataset-merge
spec:
  schedule: "0 0 1 1 *"
  suspend: true
  jobTemplate:
    spec:
      backoffLimit: 2
      template:
        spec:
          restartPolicy: Never
          containers:
            - name: merge
              image: registry.example.com/tangle:latest
              command: ["tangle", "dataset", "merge", "/data/paper_bin_10"]
              volumeMounts:
                - { name: data, mountPath: /data }
          volumes:
            - name: data
              persistentVolumeClaim:
                claimName: tangle-data
