# Fan one quadsim evaluation out over a Kubernetes Indexed Job: pod k runs shard k/N.
#
#   kubectl apply -f deploy/k8s/results-pvc.yaml      # once: the shared results volume
#   kubectl apply -f deploy/k8s/indexed-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/quadsim-eval-survival
#   kubectl apply -f deploy/k8s/merge-job.yaml        # trainer merge of the shards
#
# Every episode's seed is derived from (--seed, episode index), never from the pod, so the
# merged table equals what one machine running all episodes prints, bit for bit. To change the
# evaluation edit the env below (EXPERIMENT, POLICY, EPISODES, MAX_STEPS, SEED) and keep
# SHARDS = completions; put the same EXPERIMENT and RESULTS in merge-job.yaml. The image is
# built by deploy/k8s/Dockerfile (the three quadsim binaries on PATH, a font for the figures,
# the shipped policies under /opt/quadsim/policies). deploy/k8s/check validates these files.
# Needs Kubernetes >= 1.29 (backoffLimitPerIndex; GA in 1.33).
apiVersion: batch/v1
kind: Job
metadata:
  name: quadsim-eval-survival
  labels:
    app.kubernetes.io/name: quadsim
    app.kubernetes.io/component: eval
spec:
  completionMode: Indexed
  completions: 8 # = SHARDS: one pod per shard, index k = $JOB_COMPLETION_INDEX
  parallelism: 8 # pods at a time; lower it to share the cluster
  # A failed shard is retried up to twice on its own, without using up the other shards'
  # retries; its rerun is bit-identical. An index that fails 3 times is listed in the Job's
  # status.failedIndexes and the Job fails once the others are done.
  backoffLimitPerIndex: 2
  podFailurePolicy:
    rules:
      # Evicted or preempted pods (node drain, a higher-priority pod) do not count as failures.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  activeDeadlineSeconds: 14400 # the whole Job, like Slurm's --time
  ttlSecondsAfterFinished: 86400 # the Job and its pods are deleted a day after; results stay
  template:
    metadata:
      labels:
        app.kubernetes.io/name: quadsim
        app.kubernetes.io/component: eval
    spec:
      restartPolicy: Never # required by backoffLimitPerIndex and podFailurePolicy
      containers:
        - name: eval
          image: registry.example/quadsim:0.1.0 # build and push deploy/k8s/Dockerfile
          imagePullPolicy: IfNotPresent
          env:
            - { name: EXPERIMENT, value: survival }
            - { name: POLICY, value: /opt/quadsim/policies/imu-contacts.json } # or /policies/<file> from the ConfigMap
            - { name: EPISODES, value: "1000" }
            - { name: MAX_STEPS, value: "50000" }
            - { name: SEED, value: "0" }
            - { name: SHARDS, value: "8" } # = completions
            - { name: WORKERS, value: "2" } # = the CPUs below: one sim-server process each
            - { name: RESULTS, value: /results }
          # JOB_COMPLETION_INDEX is set by the Job controller. A pod writes into a hidden
          # .shard-k.partial and renames it to shard-k only when its evaluation succeeded, so a
          # killed pod never leaves a shard that the merge could take for a finished one.
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              dir="$RESULTS/$EXPERIMENT"
              out="$dir/shard-$JOB_COMPLETION_INDEX"
              tmp="$dir/.shard-$JOB_COMPLETION_INDEX.partial"
              mkdir -p "$dir"
              rm -rf "$tmp"
              trainer eval "$EXPERIMENT" --policy "$POLICY" --episodes "$EPISODES" \
                --max-steps "$MAX_STEPS" --seed "$SEED" --workers "$WORKERS" \
                --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --out "$tmp"
              rm -rf "$out"
              mv "$tmp" "$out"
              echo "shard ${JOB_COMPLETION_INDEX}/${SHARDS} done: $out"
          resources:
            # Requests = limits (Guaranteed QoS). The CPU limit also tells the trainer how many
            # cores it has (Rust reads the cgroup quota), which its IPC pool uses to decide
            # whether a worker may spin while it waits.
            requests: { cpu: "2", memory: 2Gi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
            - { name: policies, mountPath: /policies, readOnly: true }
            # iceoryx2 shared memory between the trainer and its sim-server workers (about 60 kB
            # per worker); a container runtime's default /dev/shm may be too small or shared.
            - { name: dshm, mountPath: /dev/shm }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: quadsim-results } # results-pvc.yaml
        - name: policies
          # Your own policy files: kubectl create configmap quadsim-policies --from-file=policy.json
          configMap: { name: quadsim-policies, optional: true }
        - name: dshm
          emptyDir: { medium: Memory, sizeLimit: 64Mi }
