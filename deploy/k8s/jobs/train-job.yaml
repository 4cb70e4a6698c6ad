# A training run as a Kubernetes Job: `ctree train` starts a job on the trainer service, follows
# it to the end and activates the model; the Job's status is the run's. One file per run:
#   kubectl create -f deploy/k8s/jobs/train-job.yaml      (generateName: a new name each time)
# Change --task / --steps / --encoder here or in a copy.
apiVersion: batch/v1
kind: Job
metadata:
  generateName: train-heat-bread-
  namespace: concepttree
  labels: {app.kubernetes.io/part-of: concepttree, app: train}
spec:
  backoffLimit: 0
  activeDeadlineSeconds: 7200
  ttlSecondsAfterFinished: 86400
  template:
    metadata: {labels: {app.kubernetes.io/part-of: concepttree, app: train}}
    spec:
      restartPolicy: Never
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: train
          image: concepttree:dev
          command: ["ctree", "train", "--task", "heat-bread", "--steps", "1000", "--activate",
                    "--trainer", "trainer:50055", "--store", "store:50054", "--policy", "policy:50053",
                    "--tls-dir", "/certs", "--identity", "operator"]
          resources:
            requests: {cpu: 100m, memory: 64Mi}
            limits: {cpu: 500m, memory: 256Mi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts: [{name: certs, mountPath: /certs, readOnly: true}]
      volumes: [{name: certs, secret: {secretName: concepttree-certs, defaultMode: 0440}}]
