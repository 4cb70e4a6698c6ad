# The services: the shared bootstrap first, each service's core (no gRPC) and handlers after.
ct_add_rooms(common store concept policy ingest trainer gateway labeler sim_controller console)
