# The ConceptTree stack on Kubernetes: `kubectl kustomize deploy/k8s/overlays/dev` renders it,
# `kubectl apply -k deploy/k8s/overlays/dev` installs it (docs/DEPLOY.md).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: concepttree
commonLabels:
  app.kubernetes.io/part-of: concepttree
resources:
  - namespace.yaml
  - store.yaml
  - concept.yaml
  - policy.yaml
  - ingest.yaml
  - trainer.yaml
  - labeler.yaml
  - gateway.yaml
  - network-policy.yaml
configMapGenerator:
  - name: concepttree-config
    files:
      - config/store.textproto
      - config/service.textproto
