# One robot cell on one machine: the seven services plus the simulated Panda controller.
#   docker build -f docker/Dockerfile -t concepttree:dev .
#   docker compose -f deploy/docker-compose.yml up -d
#   docker compose -f deploy/docker-compose.yml run --rm ctree stack status --store store:50054
# Ports are published on the host's loopback only. Every peer is authenticated with mutual TLS;
# make the certificates once (the service names are their certificates' DNS names):
#   scripts/make_certs.sh deploy/certs
# and call the stack as an operator:  ctree --tls-dir deploy/certs ... (docs/SECURITY.md).
x-service: &service
  image: concepttree:dev
  restart: unless-stopped
  stop_grace_period: 15s        # SIGTERM: in-flight calls drain (services shut down gracefully)
  volumes:
    - ct-data:/data
    - ./certs:/certs:ro
services:
  store:
    <<: *service
    entrypoint: ["store_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50054", "--db", "/data/store.db"]
    ports: ["127.0.0.1:50054:50054"]
  concept:
    <<: *service
    entrypoint: ["concept_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50052", "--store", "store:50054"]
    ports: ["127.0.0.1:50052:50052"]
    depends_on: [store]
  policy:
    <<: *service
    entrypoint: ["policy_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50053", "--store", "store:50054",
                 "--concept_service", "concept:50052"]
    ports: ["127.0.0.1:50053:50053"]
    depends_on: [store, concept]
  ingest:
    <<: *service
    entrypoint: ["ingest_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50051", "--store", "store:50054"]
    ports: ["127.0.0.1:50051:50051"]
    depends_on: [store]
  trainer:
    <<: *service
    entrypoint: ["trainer_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50055", "--store", "store:50054",
                 "--concept_service", "concept:50052", "--policy", "policy:50053"]
    ports: ["127.0.0.1:50055:50055"]
    depends_on: [store, concept, policy]
  gateway:
    <<: *service
    entrypoint: ["gateway_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50056", "--store", "store:50054",
                 "--policy", "policy:50053", "--ingest", "ingest:50051",
                 "--estop_state", "/data/gateway_estop.json"]
    ports: ["127.0.0.1:50056:50056"]
    depends_on: [store, policy, ingest]
  labeler:
    <<: *service
    entrypoint: ["labeler_service", "--tls_dir", "/certs", "--listen", "0.0.0.0:50057", "--store", "store:50054"]
    ports: ["127.0.0.1:50057:50057"]
    depends_on: [store]
  sim-controller:
    <<: *service
    entrypoint: ["sim_controller", "--tls_dir", "/certs", "--gateway", "gateway:50056", "--ingest", "ingest:50051",
                 "--robot", "panda-1", "--task", "heat-bread"]
    depends_on: [gateway, ingest]
    profiles: ["sim"]
volumes:
  ct-data: {}
