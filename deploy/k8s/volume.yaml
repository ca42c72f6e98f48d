# The volume every shard writes to and the merge reads from. Shards run on several nodes at
# once, so it must be ReadWriteMany (NFS, CephFS, EFS, Filestore, Azure Files, ...).
#
# Settings: storageClassName (one of `kubectl get storageclass` that offers ReadWriteMany)
# and the size.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cobot-sweep-results
spec:
  accessModes: ["ReadWriteMany"]
  storageClassName: nfs      # a ReadWriteMany storage class of your cluster
  resources:
    requests:
      storage: 10Gi
