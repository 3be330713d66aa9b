# The results volume that every shard pod and the merge pod mount at /results. ReadWriteMany,
# because the shard pods run on several nodes at once: use a storage class that provides it
# (NFS, CephFS, a cloud file store). 1000 survival episodes take a few MB per policy.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: quadsim-results
  labels:
    app.kubernetes.io/name: quadsim
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
  # storageClassName: nfs-client   # your cluster's ReadWriteMany class, if not the default
