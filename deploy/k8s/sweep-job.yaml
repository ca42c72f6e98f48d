# A cobot-track Monte-Carlo sweep on Kubernetes: an Indexed Job runs one shard per index
# (JOB_COMPLETION_INDEX), each writing <OUT>/<index> on a shared volume; merge-job.yaml
# then combines them.
#
#   kubectl apply -f deploy/k8s/volume.yaml       # once: the shared volume
#   kubectl apply -f deploy/k8s/sweep-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/cobot-sweep
#   kubectl apply -f deploy/k8s/merge-job.yaml
#
# Settings: the ConfigMap below, the image, and two numbers that must match it:
# completions = parallelism = SHARDS (parallelism may be smaller), cpu = THREADS.
apiVersion: v1
kind: ConfigMap
metadata:
  name: cobot-sweep-settings
data:
  SCENARIO: /opt/cobot-track/scenarios/paper_sweep.toml  # a scenario with a [sweep] table, in the image
  SAMPLES: "100000"          # sampled plants over all shards
  SHARDS: "16"               # = completions below
  THREADS: "4"               # worker threads per shard; = the cpu request below
  OUT: /results/shards       # shard I is written to OUT/I (on the shared volume)
  MERGED: /results/merged    # where merge-job.yaml writes the merged result
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cobot-sweep
spec:
  completionMode: Indexed
  completions: 16            # = SHARDS
  parallelism: 16            # shards running at once
  backoffLimit: 32           # retries over all shards (each retry resumes its checkpoint)
  podFailurePolicy:
    rules:
      - action: Ignore       # evicted or preempted pods do not count against backoffLimit
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  template:
    spec:
      restartPolicy: Never
      # SIGTERM (eviction, preemption, kubectl delete) makes cobot-track finish the samples in
      # flight and write OUT/I.checkpoint.json; give it the time to do so.
      terminationGracePeriodSeconds: 120
      containers:
        - name: shard
          image: registry.example.com/cobot-track:latest   # cobot-track on PATH, with MuJoCo
          envFrom:
            - configMapRef:
                name: cobot-sweep-settings
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              i="$JOB_COMPLETION_INDEX"
              dir="$OUT/$i"
              mkdir -p "$OUT"
              # A retried pod whose shard is complete for this very sweep does nothing, one
              # that was interrupted continues the checkpoint its predecessor wrote, and a
              # stale shard or checkpoint (the sweep changed since) is recomputed, saying so:
              # cobot-track decides (--keep-current), comparing fingerprints.
              if [ -f "$dir.checkpoint.json" ]; then
                echo "continuing from $dir.checkpoint.json"
                set -- --resume
              else
                set --
              fi
              # exec: cobot-track replaces the shell, so it is the container's only process
              # and gets the pod's SIGTERM exactly once, from the container runtime.
              exec cobot-track sweep "$SCENARIO" --samples "$SAMPLES" --shard "$i/$SHARDS" \
                --threads "$THREADS" --out "$dir" --keep-current "$@"
          resources:
            requests:
              cpu: "4"               # = THREADS
              memory: 1Gi
            limits:
              cpu: "4"
              memory: 2Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: cobot-sweep-results
