"""The terminal region Omega (24) of Section 3.1, proved in ball arithmetic (:func:`certify_alpha`,
:func:`prove_decrease`) for a named map (:func:`prediction_system`, :func:`model_name`) or estimated on samples
(:func:`estimate_alpha`); the paper's own alpha is an input."""

from .certificate import AlphaCertificate, CertificateSettings, certify_alpha, prove_decrease
from .models import PREDICTION_MODEL, ModelMap, model_name, prediction_system
from .sampled import AlphaEstimate, estimate_alpha

__all__ = [
    "AlphaCertificate",
    "CertificateSettings",
    "certify_alpha",
    "prove_decrease",
    "PREDICTION_MODEL",
    "ModelMap",
    "model_name",
    "prediction_system",
    "AlphaEstimate",
    "estimate_alpha",
]
