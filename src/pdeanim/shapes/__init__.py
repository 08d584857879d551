"""pdeanim.shapes"""
