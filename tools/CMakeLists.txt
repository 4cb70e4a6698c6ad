ct_add_rooms(ctree)
