"""Inverse analysis: from recorded capsules to a/ℓ, Ca and the membrane's shear modulus G_s, for any law
with a chart (paper §III F, §IV B; physics.md §6).

- :func:`read_measurements` reads and checks a measurements table (CSV, mapping, structured array,
  data frame), row by row;
- :func:`infer` fits every capsule under every law by the paper's algorithm (:mod:`.paper`) and by a
  likelihood fit (:mod:`.likelihood`, with the recorded contour when given), then the population
  (:mod:`.population`: one shared G_s, its drift with Λ, the law the batch prefers);
- :func:`write_report` writes the tables, the paper's Fig. 10, overlays and the verdict
  (``capsulekit infer``).
"""

from capsulekit.inverse.analysis import InverseResult, MissingChartError, infer, load_charts
from capsulekit.inverse.fit import CapsuleFit
from capsulekit.inverse.likelihood import likelihood_fit
from capsulekit.inverse.measurements import (
           Capsule,
           MeasurementError,
           Measurements,
           RejectedRow,
           read_measurements,
)
from capsulekit.inverse.paper import paper_fit
from capsulekit.inverse.population import LawComparison, PopulationFit
from capsulekit.inverse.report import write_report
from capsulekit.inverse.table import ChartTable

__all__ = ["Capsule", "CapsuleFit", "ChartTable", "InverseResult", "LawComparison", "MeasurementError",
           "Measurements", "MissingChartError", "PopulationFit", "RejectedRow", "infer", "likelihood_fit",
           "load_charts", "paper_fit", "read_measurements", "write_report"]
