# A fleet on Kubernetes: stateless concept/policy replicas behind headless Services
# (gRPC client-side load balancing: dns:///policy.concepttree.svc:50053 with
# round_robin), the store on a volume (one writer; past one node, a server database),
# training as Jobs (see trainer-job.yaml). Validate: kubectl apply --dry-run=client -f .
# Every peer uses mutual TLS (docs/SECURITY.md); the certificates come from a Secret:
#   scripts/make_certs.sh certs --host '*.concepttree.svc.cluster.local'
#   kubectl -n concepttree create secret generic concepttree-certs --from-file=certs/
# (keep certs/ca.key out of the cluster). Probes are TCP: kubelet's gRPC probe speaks no TLS.
apiVersion: v1
kind: Namespace
metadata: {name: concepttree}
---
apiVersion: apps/v1
kind: StatefulSet
metadata: {name: store, namespace: concepttree}
spec:
  serviceName: store
  replicas: 1
  selector: {matchLabels: {app: store}}
  template:
    metadata: {labels: {app: store}}
    spec:
      terminationGracePeriodSeconds: 15
      volumes: [{name: certs, secret: {secretName: concepttree-certs}}]
      containers:
        - name: store
          image: concepttree:dev
          command: ["store_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50054", "--db", "/data/store.db"]
          ports: [{containerPort: 50054, name: grpc}]
          readinessProbe: {tcpSocket: {port: 50054}, periodSeconds: 5}
          livenessProbe: {tcpSocket: {port: 50054}, periodSeconds: 10}
          volumeMounts: [{name: data, mountPath: /data}, {name: certs, mountPath: /certs, readOnly: true}]
  volumeClaimTemplates:
    - metadata: {name: data}
      spec: {accessModes: [ReadWriteOnce], resources: {requests: {storage: 20Gi}}}
---
apiVersion: v1
kind: Service
metadata: {name: store, namespace: concepttree}
spec: {selector: {app: store}, ports: [{port: 50054, name: grpc}]}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: concept, namespace: concepttree}
spec:
  replicas: 2
  selector: {matchLabels: {app: concept}}
  template:
    metadata: {labels: {app: concept}}
    spec:
      terminationGracePeriodSeconds: 15
      volumes: [{name: certs, secret: {secretName: concepttree-certs}}]
      containers:
        - name: concept
          image: concepttree:dev
          command: ["concept_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50052", "--store", "store:50054"]
          ports: [{containerPort: 50052, name: grpc}]
          readinessProbe: {tcpSocket: {port: 50052}, periodSeconds: 5}
          resources: {requests: {cpu: "1", memory: 512Mi}}
          volumeMounts: [{name: certs, mountPath: /certs, readOnly: true}]
---
apiVersion: v1
kind: Service
metadata: {name: concept, namespace: concepttree}
spec: {clusterIP: None, selector: {app: concept}, ports: [{port: 50052, name: grpc}]}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: policy, namespace: concepttree}
spec:
  replicas: 2
  selector: {matchLabels: {app: policy}}
  template:
    metadata: {labels: {app: policy}}
    spec:
      terminationGracePeriodSeconds: 15
      volumes: [{name: certs, secret: {secretName: concepttree-certs}}]
      containers:
        - name: policy
          image: concepttree:dev
          command: ["policy_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50053", "--store", "store:50054",
                    "--concept_service", "dns:///concept.concepttree.svc.cluster.local:50052"]
          ports: [{containerPort: 50053, name: grpc}]
          readinessProbe: {tcpSocket: {port: 50053}, periodSeconds: 5}
          resources: {requests: {cpu: 500m, memory: 256Mi}}
          volumeMounts: [{name: certs, mountPath: /certs, readOnly: true}]
---
apiVersion: v1
kind: Service
metadata: {name: policy, namespace: concepttree}
spec: {clusterIP: None, selector: {app: policy}, ports: [{port: 50053, name: grpc}]}
---
# Only the stack's own pods reach its ports; callers from outside come through the gateway's
# Service with an operator's or a controller's certificate.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata: {name: concepttree-internal, namespace: concepttree}
spec:
  podSelector: {}
  policyTypes: [Ingress]
  ingress:
    - from: [{podSelector: {}}]
