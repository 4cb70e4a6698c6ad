# The gateway of one robot cell (its robots' controllers connect here): one per cell, its e-stop
# latch on its own volume. A second cell is a copy of this file with another name.
apiVersion: apps/v1
kind: StatefulSet
metadata: {name: gateway}
spec:
  serviceName: gateway
  replicas: 1
  selector: {matchLabels: {app: gateway}}
  template:
    metadata: {labels: {app: gateway}}
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: gateway
          image: concepttree:dev
          command: ["gateway_service", "--tls_dir", "/certs", "--identity", "gateway", "--config", "/config/service.textproto", "--listen", "0.0.0.0:50056", "--store", "store:50054", "--policy", "dns:///policy.concepttree.svc.cluster.local:50053", "--ingest", "ingest:50051", "--estop_state", "/data/gateway_estop.json"]
          ports: [{containerPort: 50056, name: grpc}]
          readinessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50056", "--tls-dir", "/certs", "--identity", "gateway"]}, periodSeconds: 5, timeoutSeconds: 4}
          livenessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50056", "--tls-dir", "/certs", "--identity", "gateway"]}, initialDelaySeconds: 20, periodSeconds: 10, timeoutSeconds: 4, failureThreshold: 3}
          resources:
            requests: {cpu: "250m", memory: 256Mi}
            limits: {cpu: "1", memory: 1Gi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: certs, mountPath: /certs, readOnly: true}
            - {name: config, mountPath: /config, readOnly: true}
            - {name: data, mountPath: /data}
      volumes:
        - {name: certs, secret: {secretName: concepttree-certs, defaultMode: 0440}}
        - {name: config, configMap: {name: concepttree-config}}
  volumeClaimTemplates:
    - metadata: {name: data}
      spec: {accessModes: [ReadWriteOnce], resources: {requests: {storage: 1Gi}}}
---
apiVersion: v1
kind: Service
metadata: {name: gateway}
spec: {selector: {app: gateway}, ports: [{port: 50056, name: grpc}]}
