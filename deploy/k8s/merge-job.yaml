# Merges the shards of deploy/k8s/sweep-job.yaml once that Job is complete:
#
#   kubectl wait --for=condition=complete --timeout=24h job/cobot-sweep
#   kubectl apply -f deploy/k8s/merge-job.yaml
#   kubectl logs job/cobot-sweep-merge
#
# Settings: the image (the same as the sweep's); OUT and MERGED come from the ConfigMap
# cobot-sweep-settings in sweep-job.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: cobot-sweep-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/cobot-track:latest   # cobot-track on PATH, with MuJoCo
          envFrom:
            - configMapRef:
                name: cobot-sweep-settings
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              # Every complete shard folder is passed on; cobot-track checks that they
              # belong to one sweep and names the shards that are missing.
              set --
              for f in "$OUT"/*/shard.json; do
                if [ -f "$f" ]; then set -- "$@" "${f%/shard.json}"; fi
              done
              if [ "$#" -eq 0 ]; then echo "no complete shard in $OUT" >&2; exit 1; fi
              exec cobot-track sweep-merge "$@" --out "$MERGED"
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: cobot-sweep-results
