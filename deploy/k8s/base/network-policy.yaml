# Only the stack's own pods reach its ports. The operator's tools (ctree, the console, the Python
# client) and the robots' controllers come in through the gateway (and, for training and audit,
# the trainer, store and policy) from a namespace labelled concepttree.io/operator=true; every
# one of them still needs a certificate of the right role (docs/SECURITY.md).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata: {name: concepttree-internal}
spec:
  podSelector: {}
  policyTypes: [Ingress]
  ingress:
    - from: [{podSelector: {}}]
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata: {name: concepttree-operator-ingress}
spec:
  podSelector:
    matchExpressions: [{key: app, operator: In, values: [gateway, ingest, trainer, store, policy]}]
  policyTypes: [Ingress]
  ingress:
    - from: [{namespaceSelector: {matchLabels: {concepttree.io/operator: "true"}}}]
      ports: [{port: 50056}, {port: 50051}, {port: 50055}, {port: 50054}, {port: 50053}]
