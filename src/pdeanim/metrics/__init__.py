"""Metrics computed from vertex positions and motion models.

``pdeanim.metrics`` holds the swimming metrics; ``pdeanim.metrics.gait`` the
walking ones and ``pdeanim.metrics.transfer`` the transfer-quality ones.
"""
