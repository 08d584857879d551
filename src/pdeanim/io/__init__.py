"""pdeanim.io"""
