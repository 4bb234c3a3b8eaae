# The studies as a Kubernetes Indexed Job: pod i runs slice i of 8 into the shared volume;
# a second Job (below) merges them once all 8 completed:
#
#   kubectl apply -f docs/cluster/k8s-studies.yaml
#   kubectl wait --for=condition=complete job/maglev-studies --timeout=2h
#   kubectl apply -f docs/cluster/k8s-merge.yaml
#
# The image is this repository built with `cargo build --release` and the binaries in its PATH
# (docs/CLUSTER.md). The margins run the same way with `maglev-plant margins ... --shard` and
# completions: 5; their real-time runs need two dedicated cores and a /dev/shm of their own.
apiVersion: batch/v1
kind: Job
metadata:
  name: maglev-studies
spec:
  completions: 8
  parallelism: 8
  completionMode: Indexed
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: studies
          image: maglev-hil:latest
          command: ["sh", "-c"]
          args:
            - maglev-plant studies --model both --shard "$JOB_COMPLETION_INDEX/8" --jobs 2 --quiet --out "/results/studies-$JOB_COMPLETION_INDEX"
          resources:
            requests: { cpu: "2", memory: 2Gi }
            limits: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: maglev-results }
