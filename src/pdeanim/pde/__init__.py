"""pdeanim.pde"""
