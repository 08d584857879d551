"""pdeanim.motion"""
