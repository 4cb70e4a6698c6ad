# A training run as a Kubernetes Job: the trainer runs one job and exits.
# (The long-running trainer_service is the single-cell alternative.)
apiVersion: batch/v1
kind: Job
metadata: {generateName: train-heat-bread-, namespace: concepttree}
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: train
          image: concepttree:dev
          command: ["ctree", "train", "--task", "heat-bread", "--trainer", "trainer:50055", "--activate",
                    "--tls-dir", "/certs", "--identity", "operator"]
          volumeMounts: [{name: certs, mountPath: /certs, readOnly: true}]
      volumes: [{name: certs, secret: {secretName: concepttree-certs}}]
