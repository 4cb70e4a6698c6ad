# One robot cell on one machine: the seven services, plus the simulated Panda in the "sim" profile.
# docs/DEPLOY.md has the whole walk-through; in short:
#   scripts/docker-base.sh && DOCKER_BUILDKIT=1 docker build --network host -f docker/Dockerfile -t concepttree:dev .
#   scripts/make_certs.sh deploy/certs && sudo chown -R 10001:10001 deploy/certs
#   docker-compose -f deploy/docker-compose.yml up -d                 # the stack
#   docker-compose -f deploy/docker-compose.yml --profile sim up -d   # ... with the simulated Panda
#   ctree stack status / ctree --tls-dir deploy/certs ...              # from the host, on 127.0.0.1
# Ports are published on the host's loopback only. Every peer is authenticated with mutual TLS
# (the service names are their certificates' DNS names; docs/SECURITY.md). The containers run
# as uid 10001, so the certificate files must be readable by it.
x-service: &service
  image: ${CT_IMAGE:-concepttree:dev}
  restart: unless-stopped
  stop_grace_period: 15s        # SIGTERM: in-flight calls drain (services shut down gracefully)
  volumes:
    - ct-data:/data
    - ${CT_CERTS:-./certs}:/certs:ro
    - ./config:/config:ro         # container-store.textproto, container-service.textproto
x-healthy: &healthy
  condition: service_healthy
services:
  store:
    <<: *service
    entrypoint: ["store_service", "--config", "/config/container-store.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50054", "--db", "/data/store.db",
                 "--sync_full"]
    environment: {CT_HEALTH_ADDR: "store:50054", CT_TLS_DIR: /certs, CT_IDENTITY: store}
    ports: ["127.0.0.1:50054:50054"]
  concept:
    <<: *service
    entrypoint: ["concept_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50052", "--store", "store:50054"]
    environment: {CT_HEALTH_ADDR: "concept:50052", CT_TLS_DIR: /certs, CT_IDENTITY: concept}
    ports: ["127.0.0.1:50052:50052"]
    depends_on: {store: *healthy}
  policy:
    <<: *service
    entrypoint: ["policy_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50053", "--store", "store:50054",
                 "--concept_service", "concept:50052"]
    environment: {CT_HEALTH_ADDR: "policy:50053", CT_TLS_DIR: /certs, CT_IDENTITY: policy}
    ports: ["127.0.0.1:50053:50053"]
    depends_on: {store: *healthy, concept: *healthy}
  ingest:
    <<: *service
    entrypoint: ["ingest_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50051", "--store", "store:50054"]
    environment: {CT_HEALTH_ADDR: "ingest:50051", CT_TLS_DIR: /certs, CT_IDENTITY: ingest}
    ports: ["127.0.0.1:50051:50051"]
    depends_on: {store: *healthy}
  trainer:
    <<: *service
    entrypoint: ["trainer_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50055", "--store", "store:50054",
                 "--concept_service", "concept:50052", "--policy", "policy:50053"]
    environment: {CT_HEALTH_ADDR: "trainer:50055", CT_TLS_DIR: /certs, CT_IDENTITY: trainer}
    ports: ["127.0.0.1:50055:50055"]
    depends_on: {store: *healthy, concept: *healthy, policy: *healthy}
  gateway:
    <<: *service
    entrypoint: ["gateway_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50056", "--store", "store:50054",
                 "--policy", "policy:50053", "--ingest", "ingest:50051",
                 "--estop_state", "/data/gateway_estop.json"]
    environment: {CT_HEALTH_ADDR: "gateway:50056", CT_TLS_DIR: /certs, CT_IDENTITY: gateway}
    ports: ["127.0.0.1:50056:50056"]
    depends_on: {store: *healthy, policy: *healthy, ingest: *healthy}
  labeler:
    <<: *service
    entrypoint: ["labeler_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "0.0.0.0:50057", "--store", "store:50054"]
    environment: {CT_HEALTH_ADDR: "labeler:50057", CT_TLS_DIR: /certs, CT_IDENTITY: labeler}
    ports: ["127.0.0.1:50057:50057"]
    depends_on: {store: *healthy}
  # The simulated Panda (test variation): streams its camera to ingest and takes skills from the
  # gateway. Its certificate (role controller, CN panda-1) is the robot id the gateway believes.
  sim-controller:
    <<: *service
    entrypoint: ["sim_controller", "--tls_dir", "/certs", "--gateway", "gateway:50056", "--ingest", "ingest:50051",
                 "--robot", "panda-1", "--task", "heat-bread", "--split", "test"]
    depends_on: {gateway: *healthy, ingest: *healthy}
    profiles: ["sim"]
volumes:
  ct-data: {}
