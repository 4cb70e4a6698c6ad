# Camera ingest: holds each stream's latest frame in memory, so one replica per set of cells.
apiVersion: apps/v1
kind: Deployment
metadata: {name: ingest}
spec:
  replicas: 1
  strategy: {type: RollingUpdate, rollingUpdate: {maxUnavailable: 0, maxSurge: 1}}
  selector: {matchLabels: {app: ingest}}
  template:
    metadata: {labels: {app: ingest}}
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: ingest
          image: concepttree:dev
          command: ["ingest_service", "--tls_dir", "/certs", "--identity", "ingest", "--config", "/config/service.textproto", "--listen", "0.0.0.0:50051", "--store", "store:50054"]
          ports: [{containerPort: 50051, name: grpc}]
          readinessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50051", "--tls-dir", "/certs", "--identity", "ingest"]}, periodSeconds: 5, timeoutSeconds: 4}
          livenessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50051", "--tls-dir", "/certs", "--identity", "ingest"]}, initialDelaySeconds: 20, periodSeconds: 10, timeoutSeconds: 4, failureThreshold: 3}
          resources:
            requests: {cpu: "500m", memory: 256Mi}
            limits: {cpu: "2", memory: 1Gi}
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
metadata: {name: ingest}
spec: {selector: {app: ingest}, ports: [{port: 50051, name: grpc}]}
