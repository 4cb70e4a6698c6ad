# Override for scripts/compose-test.sh: the same stack on the host's network namespace, every
# service bound to 127.0.0.1 on its own port, so the test's traffic never leaves loopback.
#   docker-compose -f deploy/docker-compose.yml -f deploy/docker-compose.hostnet.yml --profile sim up -d
# Ports follow `ctree stack up --base-port B` (ingest B, concept B+1, policy B+2, store B+3,
# trainer B+4, gateway B+5, labeler B+6; the simulated VLM B+7); compose-test.sh sets them.
# Docker refuses published ports on a host-network container, so compose-test.sh renders the two
# files with `docker-compose config` and drops the base file's `ports` from the render.
x-hostnet: &hostnet
  network_mode: host
services:
  store:
    <<: *hostnet
    entrypoint: ["store_service", "--config", "/config/container-store.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_STORE:-53054}",
                 "--db", "/data/store.db", "--sync_full"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_STORE:-53054}"}
  concept:
    <<: *hostnet
    entrypoint: ["concept_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_CONCEPT:-53052}",
                 "--store", "127.0.0.1:${CT_PORT_STORE:-53054}"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_CONCEPT:-53052}"}
  policy:
    <<: *hostnet
    entrypoint: ["policy_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_POLICY:-53053}",
                 "--store", "127.0.0.1:${CT_PORT_STORE:-53054}", "--concept_service", "127.0.0.1:${CT_PORT_CONCEPT:-53052}"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_POLICY:-53053}"}
  ingest:
    <<: *hostnet
    entrypoint: ["ingest_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_INGEST:-53051}",
                 "--store", "127.0.0.1:${CT_PORT_STORE:-53054}"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_INGEST:-53051}"}
  trainer:
    <<: *hostnet
    entrypoint: ["trainer_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_TRAINER:-53055}",
                 "--store", "127.0.0.1:${CT_PORT_STORE:-53054}", "--concept_service", "127.0.0.1:${CT_PORT_CONCEPT:-53052}",
                 "--policy", "127.0.0.1:${CT_PORT_POLICY:-53053}"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_TRAINER:-53055}"}
  gateway:
    <<: *hostnet
    entrypoint: ["gateway_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_GATEWAY:-53056}",
                 "--store", "127.0.0.1:${CT_PORT_STORE:-53054}", "--policy", "127.0.0.1:${CT_PORT_POLICY:-53053}",
                 "--ingest", "127.0.0.1:${CT_PORT_INGEST:-53051}", "--estop_state", "/data/gateway_estop.json"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_GATEWAY:-53056}"}
  labeler:
    <<: *hostnet
    entrypoint: ["labeler_service", "--config", "/config/container-service.textproto", "--tls_dir", "/certs", "--listen", "127.0.0.1:${CT_PORT_LABELER:-53057}",
                 "--store", "127.0.0.1:${CT_PORT_STORE:-53054}"]
    environment: {CT_HEALTH_ADDR: "127.0.0.1:${CT_PORT_LABELER:-53057}"}
  # The recording robot (train variation) with the simulated VLM's OpenAI-compatible endpoint.
  sim-recorder:
    <<: *hostnet
    image: ${CT_IMAGE:-concepttree:dev}
    volumes: ["${CT_CERTS:-./certs}:/certs:ro"]
    entrypoint: ["sim_controller", "--tls_dir", "/certs", "--gateway", "127.0.0.1:${CT_PORT_GATEWAY:-53056}",
                 "--ingest", "127.0.0.1:${CT_PORT_INGEST:-53051}", "--store", "127.0.0.1:${CT_PORT_STORE:-53054}",
                 "--vlm_listen", "127.0.0.1:${CT_PORT_VLM:-53058}", "--robot", "panda-rec", "--task", "heat-bread",
                 "--split", "train", "--fps", "100", "--idle_fps", "0"]
    depends_on: {gateway: {condition: service_healthy}, ingest: {condition: service_healthy}}
    profiles: ["sim"]
  sim-controller:
    <<: *hostnet
    entrypoint: ["sim_controller", "--tls_dir", "/certs", "--gateway", "127.0.0.1:${CT_PORT_GATEWAY:-53056}",
                 "--ingest", "127.0.0.1:${CT_PORT_INGEST:-53051}", "--robot", "panda-1", "--task", "heat-bread",
                 "--split", "test", "--fps", "30", "--idle_fps", "5"]
