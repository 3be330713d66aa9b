# Fan one quadsim evaluation out over a Kubernetes Indexed Job: pod k runs shard k/N.
#
#   kubectl apply -f deploy/k8s/indexed-job.yaml
#   # when all pods completed, on a machine that mounts the same volume:
#   trainer merge /results/survival/shard-*  --out /results/survival/merged
#
# Every episode's seed is derived from (--seed, episode index), never from the pod, so the
# merged table equals what one machine running all episodes prints. Change EXPERIMENT,
# EPISODES, SHARDS (= completions = parallelism cap) and the image to yours; the image needs the
# three quadsim binaries on its PATH and the policy file under /policies.
apiVersion: batch/v1
kind: Job
metadata:
  name: quadsim-eval-survival
spec:
  completionMode: Indexed
  completions: 8          # = SHARDS
  parallelism: 8
  backoffLimit: 16        # a lost pod is retried; its shard reruns bit-identically
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: eval
          image: registry.example/quadsim:latest
          env:
            - name: EXPERIMENT
              value: survival
            - name: EPISODES
              value: "1000"
            - name: SHARDS
              value: "8"
          command: ["/bin/sh", "-c"]
          args:
            - >
              trainer eval "$EXPERIMENT" --policy /policies/imu-contacts.json
              --episodes "$EPISODES" --seed 0 --workers 2
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}"
              --out "/results/${EXPERIMENT}/shard-${JOB_COMPLETION_INDEX}" --json
          resources:
            requests: { cpu: "2", memory: 1Gi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
            - { name: policies, mountPath: /policies, readOnly: true }
            # iceoryx2 shared memory between trainer and its sim-server workers.
            - { name: dshm, mountPath: /dev/shm }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: quadsim-results }
        - name: policies
          configMap: { name: quadsim-policies }
        - name: dshm
          emptyDir: { medium: Memory, sizeLimit: 256Mi }
