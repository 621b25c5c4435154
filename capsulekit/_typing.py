"""Array aliases used in annotations across capsulekit (shapes are stated in each docstring)."""

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
