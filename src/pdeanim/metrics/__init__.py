"""Metrics computed from vertex positions and motion models.

``pdeanim.metrics`` holds the swimming metrics; ``pdeanim.metrics.gait`` the
walking ones and ``pdeanim.metrics.transfer`` the transfer-quality ones.
"""

from .swim import (amplitude_envelope, cycle_metrics, dominant_harmonic, format_report, frames_report,
                   fundamental, lateral_from_frames, length_change, mesh_volume, midline_lengths, phase_profile,
                   seam_continuity, seam_error, strouhal, travelling_index, volume_change, wavelength)

__all__ = ["amplitude_envelope", "cycle_metrics", "dominant_harmonic", "format_report", "frames_report",
           "fundamental", "lateral_from_frames", "length_change", "mesh_volume", "midline_lengths",
           "phase_profile", "seam_continuity", "seam_error", "strouhal", "travelling_index", "volume_change",
           "wavelength"]
