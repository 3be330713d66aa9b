# Join the shards that indexed-job.yaml wrote into the table one machine prints:
#
#   kubectl wait --for=condition=complete --timeout=24h job/quadsim-eval-survival
#   kubectl apply -f deploy/k8s/merge-job.yaml
#   kubectl logs job/quadsim-merge-survival        # the table
#
# It writes $RESULTS/$EXPERIMENT/merged/{episodes.jsonl,summary.json} and, for the open-loop gait
# run beside the policy, merged/open-loop/: the same files, byte for byte, as an unsharded
# `trainer eval --out` writes. trainer merge refuses a missing or duplicated shard and shards of
# another evaluation (experiment, episode count, seed, policy or config differ) with an error
# naming the problem, and this Job then fails. EXPERIMENT and RESULTS must match indexed-job.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: quadsim-merge-survival
  labels:
    app.kubernetes.io/name: quadsim
    app.kubernetes.io/component: merge
spec:
  backoffLimit: 1
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: quadsim
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example/quadsim:0.1.0 # the same image as indexed-job.yaml
          imagePullPolicy: IfNotPresent
          env:
            - { name: EXPERIMENT, value: survival }
            - { name: RESULTS, value: /results }
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              dir="$RESULTS/$EXPERIMENT"
              rm -rf "$dir/merged"
              trainer merge "$dir"/shard-* --out "$dir/merged"
              if [ -d "$dir/shard-0/open-loop" ]; then
                trainer merge "$dir"/shard-*/open-loop --out "$dir/merged/open-loop"
              fi
          resources:
            requests: { cpu: 500m, memory: 512Mi }
            limits: { cpu: "1", memory: 1Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: quadsim-results }
