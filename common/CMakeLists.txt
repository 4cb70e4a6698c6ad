# The method library, bottom up: each room after the rooms it needs.
ct_add_rooms(util image recording concept_set vlm tree concept linear metrics model encoder pipeline sim store experiment)
