# A development cluster (one node, kind / minikube): one replica of everything, smaller
# requests, the locally built image. `kubectl apply -k deploy/k8s/overlays/dev`.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
bases:
  - ../../base
images:
  - name: concepttree
    newName: concepttree
    newTag: dev
patchesStrategicMerge:
  - replicas.yaml
