"""pdeanim.extract"""
