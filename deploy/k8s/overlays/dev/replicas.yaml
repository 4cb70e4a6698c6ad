apiVersion: apps/v1
kind: Deployment
metadata: {name: concept, namespace: concepttree}
spec:
  replicas: 1
  template:
    spec:
      containers:
        - name: concept
          resources: {requests: {cpu: 250m, memory: 256Mi}}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: policy, namespace: concepttree}
spec:
  replicas: 1
  template:
    spec:
      containers:
        - name: policy
          resources: {requests: {cpu: 250m, memory: 128Mi}}
