"""pdeanim.render"""
