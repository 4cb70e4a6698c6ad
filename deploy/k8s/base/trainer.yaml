# The trainer: runs training jobs (train-job.yaml starts one and follows it).
apiVersion: apps/v1
kind: Deployment
metadata: {name: trainer}
spec:
  replicas: 1
  strategy: {type: RollingUpdate, rollingUpdate: {maxUnavailable: 0, maxSurge: 1}}
  selector: {matchLabels: {app: trainer}}
  template:
    metadata: {labels: {app: trainer}}
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: trainer
          image: concepttree:dev
          command: ["trainer_service", "--tls_dir", "/certs", "--identity", "trainer", "--config", "/config/service.textproto", "--listen", "0.0.0.0:50055", "--store", "store:50054", "--concept_service", "dns:///concept.concepttree.svc.cluster.local:50052", "--policy", "dns:///policy.concepttree.svc.cluster.local:50053"]
          ports: [{containerPort: 50055, name: grpc}]
          readinessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50055", "--tls-dir", "/certs", "--identity", "trainer"]}, periodSeconds: 5, timeoutSeconds: 4}
          livenessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50055", "--tls-dir", "/certs", "--identity", "trainer"]}, initialDelaySeconds: 20, periodSeconds: 10, timeoutSeconds: 4, failureThreshold: 3}
          resources:
            requests: {cpu: "1", memory: 1Gi}
            limits: {cpu: "2", memory: 4Gi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: certs, mountPath: /certs, readOnly: true}
            - {name: config, mountPath: /config, readOnly: true}
            - {name: tmp, mountPath: /data}
      volumes:
        - {name: certs, secret: {secretName: concepttree-certs, defaultMode: 0440}}
        - {name: config, configMap: {name: concepttree-config}}
        - {name: tmp, emptyDir: {}}
---
apiVersion: v1
kind: Service
metadata: {name: trainer}
spec: {selector: {app: trainer}, ports: [{port: 50055, name: grpc}]}
