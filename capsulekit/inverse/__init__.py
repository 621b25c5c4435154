"""Inverse analysis (charts -> a/ℓ, Ca, G_s); built on the forward model once it lands."""
