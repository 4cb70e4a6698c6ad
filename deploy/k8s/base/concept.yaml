# Concept layers (stateless): scale horizontally; the policy reaches every replica through the
# headless Service (dns:/// target, client-side round robin).
apiVersion: apps/v1
kind: Deployment
metadata: {name: concept}
spec:
  replicas: 2
  strategy: {type: RollingUpdate, rollingUpdate: {maxUnavailable: 0, maxSurge: 1}}
  selector: {matchLabels: {app: concept}}
  template:
    metadata: {labels: {app: concept}}
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: concept
          image: concepttree:dev
          command: ["concept_service", "--tls_dir", "/certs", "--identity", "concept", "--config", "/config/service.textproto", "--listen", "0.0.0.0:50052", "--store", "store:50054"]
          ports: [{containerPort: 50052, name: grpc}]
          readinessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50052", "--tls-dir", "/certs", "--identity", "concept"]}, periodSeconds: 5, timeoutSeconds: 4}
          livenessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50052", "--tls-dir", "/certs", "--identity", "concept"]}, initialDelaySeconds: 20, periodSeconds: 10, timeoutSeconds: 4, failureThreshold: 3}
          resources:
            requests: {cpu: "1", memory: 512Mi}
            limits: {cpu: "2", memory: 2Gi}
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
metadata: {name: concept}
spec: {clusterIP: None, selector: {app: concept}, ports: [{port: 50052, name: grpc}]}
