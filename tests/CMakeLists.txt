# Tests per library, in the library order; the service, CLI and demo tests start binaries.
ct_add_rooms(util image recording concept_set vlm tree concept linear metrics model encoder pipeline sim store experiment
             policy ingest trainer gateway console services cli demo deploy fuzz)
