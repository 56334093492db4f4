# A fleet campaign as a Kubernetes Indexed Job: 32 pods, each one shard, on a shared volume;
# then a second Job merges them.
#
#   kubectl apply -f docs/cluster/k8s-campaign.yaml -l step=shards
#   kubectl wait --for=condition=complete job/fleet-campaign --timeout=6h
#   kubectl apply -f docs/cluster/k8s-campaign.yaml -l step=merge
#
# (Kubernetes has no dependency between Jobs; `fleet batch merge` refuses, exit 2, a missing,
# doubled or incomplete shard, so a merge started too early fails loudly and can be re-applied.)
#
# Kubernetes gives each pod JOB_COMPLETION_INDEX but not the number of completions, so the
# command says `--shard auto/32`: keep it equal to `completions`. A pod that fails is retried
# with the same index (it replaces its shard's directory). /dev/shm is a memory volume: the
# default 64 MiB of a container is too small for iceoryx2's segments.
apiVersion: batch/v1
kind: Job
metadata:
  name: fleet-campaign
  labels:
    app: fleet
    step: shards
spec:
  completionMode: Indexed
  completions: 32
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    metadata:
      labels:
        app: fleet
    spec:
      restartPolicy: Never
      containers:
        - name: fleet
          image: ghcr.io/example/fleet:latest
          command:
            - fleet
            - batch
            - ch3-partial-fault
            - --seeds
            - "100"
            - --set
            - control.gains.alpha=[3.4,4],[5,4]
            - --jobs
            - "1"
            - --shard
            - auto/32
            - --out
            - /campaign
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          volumeMounts:
            - name: campaign
              mountPath: /campaign
            - name: shm
              mountPath: /dev/shm
      volumes:
        - name: campaign
          persistentVolumeClaim:
            claimName: fleet-campaign
        - name: shm
          emptyDir:
            medium: Memory
            sizeLimit: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: fleet-campaign-merge
  labels:
    app: fleet
    step: merge
spec:
  backoffLimit: 0
  template:
    metadata:
      labels:
        app: fleet
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: ghcr.io/example/fleet:latest
          command: ["fleet", "batch", "merge", "/campaign", "--out", "/campaign/merged"]
          volumeMounts:
            - name: campaign
              mountPath: /campaign
      volumes:
        - name: campaign
          persistentVolumeClaim:
            claimName: fleet-campaign
