"""Mismatch diagnosis: where a batch of recorded capsules departs from the base model, which physics
the model left out, its value, and the batch refitted with it.

- :func:`diagnose` runs it on a batch (:mod:`.analysis`);
- :mod:`.residuals` measures where each contour leaves its fitted simulation, by region;
- :mod:`.hypotheses` holds the candidate physics (:class:`Hypothesis`; plugins add their own through the
  entry-point group ``capsulekit.hypotheses``), :mod:`.score` and :mod:`.ranking` test them,
  :mod:`.refit` analyses the batch again with the one named.
"""

from capsulekit.diagnosis.analysis import (
           Diagnosis,
           DiagnosisError,
           diagnose,
           hypotheses,
           pixel_size_from_walls,
)
from capsulekit.diagnosis.hypotheses import Hypothesis, Point, Prediction, Setting
from capsulekit.diagnosis.ranking import HypothesisScore, RegionTest, Verdict
from capsulekit.diagnosis.residuals import REGIONS, ContourResidual, contour_residual

__all__ = ["REGIONS", "ContourResidual", "Diagnosis", "DiagnosisError", "Hypothesis", "HypothesisScore", "Point",
           "Prediction", "RegionTest", "Setting", "Verdict", "contour_residual", "diagnose", "hypotheses",
           "pixel_size_from_walls"]
