"""pdeanim.viewer"""
