# The labeler: asks the lab's OpenAI-compatible VLM about stored windows (its endpoint comes with each job).
apiVersion: apps/v1
kind: Deployment
metadata: {name: labeler}
spec:
  replicas: 1
  strategy: {type: RollingUpdate, rollingUpdate: {maxUnavailable: 0, maxSurge: 1}}
  selector: {matchLabels: {app: labeler}}
  template:
    metadata: {labels: {app: labeler}}
    spec:
      terminationGracePeriodSeconds: 20
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: labeler
          image: concepttree:dev
          command: ["labeler_service", "--tls_dir", "/certs", "--identity", "labeler", "--config", "/config/service.textproto", "--listen", "0.0.0.0:50057", "--store", "store:50054"]
          ports: [{containerPort: 50057, name: grpc}]
          readinessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50057", "--tls-dir", "/certs", "--identity", "labeler"]}, periodSeconds: 5, timeoutSeconds: 4}
          livenessProbe: {exec: {command: ["ctree", "health", "127.0.0.1:50057", "--tls-dir", "/certs", "--identity", "labeler"]}, initialDelaySeconds: 20, periodSeconds: 10, timeoutSeconds: 4, failureThreshold: 3}
          resources:
            requests: {cpu: "100m", memory: 128Mi}
            limits: {cpu: "1", memory: 512Mi}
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
metadata: {name: labeler}
spec: {selector: {app: labeler}, ports: [{port: 50057, name: grpc}]}
