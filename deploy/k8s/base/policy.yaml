# The policy (stateless): scale horizontally; gateways reach every replica through the headless
# Service (dns:/// target, client-side round robin).
apiVersion: apps/v1
kind: Deployment
metadata: {name: policy}
spec:
  replicas: 2
  strategy: {type: RollingUpdate, rollingUpdate: {maxUnavailable: 0, maxSurge: 1}}
  selector: {matchLabels: {app: policy}}
  template:
    metadata: {labels: {app: policy}}
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: policy
          image: concepttree:dev
          command: ["policy_service", "--tls_dir", "/certs", "--identity", "policy", "--config", "/config/service.textproto", "--listen", "0.0.0.0:50053", "--store", "store:50054", "--concept_service", "dns:///concept.concepttree.svc.cluster.local:50052"]
          ports: [{containerPort: 50053, name: grpc}]
          readinessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50053", "--tls-dir", "/certs", "--identity", "policy"]}, periodSeconds: 5, timeoutSeconds: 4}
          livenessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50053", "--tls-dir", "/certs", "--identity", "policy"]}, initialDelaySeconds: 20, periodSeconds: 10, timeoutSeconds: 4, failureThreshold: 3}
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
metadata: {name: policy}
spec: {clusterIP: None, selector: {app: policy}, ports: [{port: 50053, name: grpc}]}
