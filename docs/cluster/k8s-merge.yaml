# Merges the shards the Indexed Job k8s-studies.yaml wrote (run it once that Job completed).
apiVersion: batch/v1
kind: Job
metadata:
  name: maglev-studies-merge
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: maglev-hil:latest
          command: ["sh", "-c"]
          args:
            - maglev-plant merge /results/studies-*/ --out /results/studies
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: maglev-results }
